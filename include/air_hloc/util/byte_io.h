// Little-endian byte serialisation for the binary file formats (the map file): a writer
// that appends plain values to a string, a bounds-checked reader over borrowed bytes, and
// the zlib CRC-32 they are checksummed with.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "byte_io.h writes and reads the little-endian layout by memcpy: add byte swapping"
#endif

namespace air_hloc {

class ByteWriter {
 public:
  template <typename T>
  void Put(T value) {
    static_assert(std::is_trivially_copyable<T>::value, "plain values only");
    const char* p = reinterpret_cast<const char*>(&value);
    bytes_.append(p, sizeof(T));
  }
  // A uint32 length, then the bytes.
  void PutString(const std::string& s);
  std::string& bytes() { return bytes_; }

 private:
  std::string bytes_;
};

// Every read is checked against the end, so corrupted counts fail cleanly instead of
// reading past the buffer. After a failed read the position is unspecified: stop there.
class ByteReader {
 public:
  ByteReader(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  template <typename T>
  bool Get(T* value) {
    static_assert(std::is_trivially_copyable<T>::value, "plain values only");
    if (size_ - pos_ < sizeof(T)) return false;
    std::memcpy(value, data_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  // The format of ByteWriter::PutString.
  bool GetString(std::string* s);
  size_t remaining() const { return size_ - pos_; }

 private:
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
};

// zlib's CRC-32: Crc32(Crc32Init(), a, n) continued over later blocks.
uint32_t Crc32Init();
uint32_t Crc32(uint32_t crc, const void* data, size_t size);

}  // namespace air_hloc
