#include "air_hloc/util/byte_io.h"

#include <zlib.h>

namespace air_hloc {

void ByteWriter::PutString(const std::string& s) {
  Put<uint32_t>(static_cast<uint32_t>(s.size()));
  bytes_.append(s);
}

bool ByteReader::GetString(std::string* s) {
  uint32_t length;
  if (!Get(&length) || size_ - pos_ < length) return false;
  s->assign(reinterpret_cast<const char*>(data_ + pos_), length);
  pos_ += length;
  return true;
}

uint32_t Crc32Init() { return Crc32(0, nullptr, 0); }

uint32_t Crc32(uint32_t crc, const void* data, size_t size) {
  return static_cast<uint32_t>(crc32_z(crc, static_cast<const Bytef*>(data), size));
}

}  // namespace air_hloc
