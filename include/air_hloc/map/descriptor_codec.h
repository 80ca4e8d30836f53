// Conversions between float32 descriptors and the map file's storage encodings (IEEE
// float16, uint8), shared by the full map load, the memory-mapped accessors and the writer.
#pragma once

#include <cstddef>
#include <cstdint>

#include "air_hloc/features/local_features.h"
#include "air_hloc/features/sift.h"

namespace air_hloc {

// n IEEE half values to float (exact). Uses F16C when an x86 CPU has it (checked once at
// run time, so builds without -march=native still get it), NEON on aarch64, else
// Eigen::half.
void HalfToFloat(const uint16_t* in, size_t n, float* out);
// n floats to IEEE half, rounding to nearest even (as Eigen::half does).
void FloatToHalf(const float* in, size_t n, uint16_t* out);

// Bytes per stored descriptor value.
size_t EncodedValueSize(DescriptorPrecision encoding);

// rows x cols stored values (row-major, `encoding`) to float32 rows in *out (resized).
// uint8 rows are re-normalised, as QuantizeDescriptors does, so both loads agree exactly.
void DecodeDescriptorRows(DescriptorPrecision encoding, const uint8_t* data, Eigen::Index rows,
                          Eigen::Index cols, DescriptorMatrix* out);

}  // namespace air_hloc
