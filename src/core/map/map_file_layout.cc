#include "map_file_layout.h"

#include <cstring>
#include <limits>

namespace air_hloc {
namespace map_file_internal {

std::string TagName(uint32_t tag) {
  std::string name(4, ' ');
  for (int i = 0; i < 4; ++i) name[i] = static_cast<char>((tag >> (8 * i)) & 0xff);
  return name;
}

size_t AlignUp(size_t value) { return (value + kAlignment - 1) / kAlignment * kAlignment; }

uint64_t ElementSize(DType dtype) {
  switch (dtype) {
    case kFloat32:
      return 4;
    case kInt64:
      return 8;
    case kFloat16:
      return 2;
    case kUint8:
      return 1;
  }
  return 1;
}

DescriptorPrecision DescriptorEncoding(DType dtype) {
  switch (dtype) {
    case kFloat16:
      return DescriptorPrecision::kFloat16;
    case kUint8:
      return DescriptorPrecision::kUint8;
    default:
      return DescriptorPrecision::kFloat32;
  }
}

DType DescriptorDType(DescriptorPrecision precision) {
  switch (precision) {
    case DescriptorPrecision::kFloat16:
      return kFloat16;
    case DescriptorPrecision::kUint8:
      return kUint8;
    default:
      return kFloat32;
  }
}

bool ParseArray(const Span& span, DType dtype, ArrayView* view, std::string* error) {
  ByteReader r(span.data, span.size);
  uint32_t stored_dtype, reserved;
  if (span.size < kArrayHeaderSize || !r.Get(&stored_dtype) || !r.Get(&reserved) ||
      !r.Get(&view->rows) || !r.Get(&view->cols)) {
    *error = "array section too short";
    return false;
  }
  view->dtype = dtype;
  if (stored_dtype != dtype) {
    *error = "array has element type " + std::to_string(stored_dtype) + ", expected " +
             std::to_string(dtype);
    return false;
  }
  // Rows without columns hold no data, so nothing bounds their count by the section size,
  // and their data pointer would be null: no writer makes them. Columns become int
  // dimensions.
  if ((view->rows > 0 && view->cols == 0) ||
      view->cols > static_cast<uint64_t>(std::numeric_limits<int>::max())) {
    *error = "array of " + std::to_string(view->rows) + " x " + std::to_string(view->cols) +
             " has a bad shape";
    return false;
  }
  const uint64_t element = ElementSize(dtype);
  const uint64_t available = span.size - kArrayHeaderSize;
  // Division instead of rows * cols * element, which could overflow.
  const bool fits =
      view->cols == 0 || view->rows == 0 ||
      (view->cols <= available / element && view->rows == available / element / view->cols &&
       available % (element * view->cols) == 0);
  if (!fits || ((view->rows == 0 || view->cols == 0) && available != 0)) {
    *error = "array of " + std::to_string(view->rows) + " x " + std::to_string(view->cols) +
             " does not match its section size " + std::to_string(span.size);
    return false;
  }
  view->data = span.data + kArrayHeaderSize;
  return true;
}

bool ParseDescriptorArray(const Span& span, ArrayView* view, std::string* error) {
  uint32_t stored_dtype = 0;
  if (span.size >= sizeof(stored_dtype))
    std::memcpy(&stored_dtype, span.data, sizeof(stored_dtype));
  // Anything else would be sized with one element type and decoded with another.
  const DType dtype = stored_dtype == kFloat16 || stored_dtype == kUint8
                          ? static_cast<DType>(stored_dtype)
                          : kFloat32;
  return ParseArray(span, dtype, view, error);
}

bool ReadFloatMatrix(const Span& span, DescriptorMatrix* m, std::string* error) {
  ArrayView view;
  if (!ParseArray(span, kFloat32, &view, error)) return false;
  m->resize(static_cast<Eigen::Index>(view.rows), static_cast<Eigen::Index>(view.cols));
  if (m->size() > 0) std::memcpy(m->data(), view.data, sizeof(float) * m->size());
  return true;
}

bool SectionTable::Find(uint32_t tag, Span* span) const {
  for (const auto& entry : entries_) {
    if (entry.first == tag) {
      *span = entry.second;
      return true;
    }
  }
  return false;
}

bool SectionTable::Require(uint32_t tag, Span* span, std::string* error) const {
  if (Find(tag, span)) return true;
  *error = "missing section " + TagName(tag);
  return false;
}

size_t Chunk::Bytes() const {
  switch (encoding) {
    case kRaw:
    case kFloatToUint8:
      return count;
    case kFloatToHalf:
      return 2 * count;
    case kMappedImage:
      return ElementSize(target) * count;
  }
  return count;
}

size_t OutSection::Size() const {
  size_t size = head.size();
  for (const Chunk& chunk : chunks) size += chunk.Bytes();
  return size;
}

std::string ArrayHeader(DType dtype, uint64_t rows, uint64_t cols) {
  ByteWriter w;
  w.Put<uint32_t>(dtype);
  w.Put<uint32_t>(0);
  w.Put<uint64_t>(rows);
  w.Put<uint64_t>(cols);
  w.bytes().resize(kArrayHeaderSize, '\0');
  return w.bytes();
}

}  // namespace map_file_internal
}  // namespace air_hloc
