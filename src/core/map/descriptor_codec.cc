#include "air_hloc/map/descriptor_codec.h"

#include <cstring>

#if defined(__x86_64__) || defined(__i386__)
#include <cpuid.h>
#include <immintrin.h>
#define AIR_HLOC_X86 1
#elif defined(__aarch64__)
#include <arm_neon.h>  // armv8-a has half conversions in its baseline: no dispatch needed
#define AIR_HLOC_NEON 1
#endif

namespace air_hloc {
namespace {

void HalfToFloatScalar(const uint16_t* in, size_t n, float* out) {
  for (size_t i = 0; i < n; ++i) {
    out[i] = static_cast<float>(Eigen::numext::bit_cast<Eigen::half>(in[i]));
  }
}

void FloatToHalfScalar(const float* in, size_t n, uint16_t* out) {
  for (size_t i = 0; i < n; ++i) out[i] = Eigen::numext::bit_cast<uint16_t>(Eigen::half(in[i]));
}

#ifdef AIR_HLOC_X86
// Compiled for F16C whatever the build flags, called only when the CPU has it.
__attribute__((target("avx,f16c"))) void HalfToFloatF16c(const uint16_t* in, size_t n, float* out) {
  size_t i = 0;
  for (; i + 16 <= n; i += 16) {
    const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(in + i));
    const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(in + i + 8));
    _mm256_storeu_ps(out + i, _mm256_cvtph_ps(a));
    _mm256_storeu_ps(out + i + 8, _mm256_cvtph_ps(b));
  }
  for (; i + 8 <= n; i += 8) {
    const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(in + i));
    _mm256_storeu_ps(out + i, _mm256_cvtph_ps(a));
  }
  for (; i < n; ++i) out[i] = _cvtsh_ss(in[i]);
}

__attribute__((target("avx,f16c"))) void FloatToHalfF16c(const float* in, size_t n, uint16_t* out) {
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m128i h = _mm256_cvtps_ph(_mm256_loadu_ps(in + i), _MM_FROUND_TO_NEAREST_INT);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i), h);
  }
  for (; i < n; ++i) out[i] = _cvtss_sh(in[i], _MM_FROUND_TO_NEAREST_INT);
}

bool HasF16c() {
  // CPUID leaf 1, ECX bit 29: clang 14's __builtin_cpu_supports does not know "f16c".
  static const bool has = [] {
    unsigned eax = 0, ebx = 0, ecx = 0, edx = 0;
    return __builtin_cpu_supports("avx") && __get_cpuid(1, &eax, &ebx, &ecx, &edx) != 0 &&
           (ecx & bit_F16C) != 0;
  }();
  return has;
}
#endif

#ifdef AIR_HLOC_NEON
void HalfToFloatNeon(const uint16_t* in, size_t n, float* out) {
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const float16x8_t h = vreinterpretq_f16_u16(vld1q_u16(in + i));
    vst1q_f32(out + i, vcvt_f32_f16(vget_low_f16(h)));
    vst1q_f32(out + i + 4, vcvt_high_f32_f16(h));
  }
  for (; i + 4 <= n; i += 4) {
    vst1q_f32(out + i, vcvt_f32_f16(vreinterpret_f16_u16(vld1_u16(in + i))));
  }
  HalfToFloatScalar(in + i, n - i, out + i);
}

// vcvt rounds with the FPCR mode, round to nearest even unless a caller changed it.
void FloatToHalfNeon(const float* in, size_t n, uint16_t* out) {
  size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    vst1_u16(out + i, vreinterpret_u16_f16(vcvt_f16_f32(vld1q_f32(in + i))));
  }
  FloatToHalfScalar(in + i, n - i, out + i);
}
#endif

}  // namespace

void HalfToFloat(const uint16_t* in, size_t n, float* out) {
#ifdef AIR_HLOC_X86
  if (HasF16c()) return HalfToFloatF16c(in, n, out);
#elif defined(AIR_HLOC_NEON)
  return HalfToFloatNeon(in, n, out);
#endif
  HalfToFloatScalar(in, n, out);
}

void FloatToHalf(const float* in, size_t n, uint16_t* out) {
#ifdef AIR_HLOC_X86
  if (HasF16c()) return FloatToHalfF16c(in, n, out);
#elif defined(AIR_HLOC_NEON)
  return FloatToHalfNeon(in, n, out);
#endif
  FloatToHalfScalar(in, n, out);
}

size_t EncodedValueSize(DescriptorPrecision encoding) {
  switch (encoding) {
    case DescriptorPrecision::kFloat16:
      return 2;
    case DescriptorPrecision::kUint8:
      return 1;
    default:
      return 4;
  }
}

void DecodeDescriptorRows(DescriptorPrecision encoding, const uint8_t* data, Eigen::Index rows,
                          Eigen::Index cols, DescriptorMatrix* out) {
  out->resize(rows, cols);
  const size_t n = static_cast<size_t>(out->size());
  if (n == 0) return;
  float* dst = out->data();
  switch (encoding) {
    case DescriptorPrecision::kFloat32:
      std::memcpy(dst, data, n * sizeof(float));
      return;
    case DescriptorPrecision::kFloat16: {
      // The file's arrays are 64-byte aligned, but a row offset need not keep uint16_t
      // alignment for a hand-made buffer: the SIMD paths load unaligned anyway, and the
      // scalar path is only a fallback.
      if (reinterpret_cast<uintptr_t>(data) % alignof(uint16_t) == 0) {
        HalfToFloat(reinterpret_cast<const uint16_t*>(data), n, dst);
      } else {
        for (size_t i = 0; i < n; ++i) {
          uint16_t bits;
          std::memcpy(&bits, data + 2 * i, 2);
          HalfToFloatScalar(&bits, 1, dst + i);
        }
      }
      return;
    }
    case DescriptorPrecision::kUint8:
      for (size_t i = 0; i < n; ++i) dst[i] = data[i] / 255.0f;
      for (Eigen::Index r = 0; r < rows; ++r) {
        const float norm = out->row(r).norm();
        if (norm > 0) out->row(r) /= norm;
      }
      return;
  }
}

}  // namespace air_hloc
