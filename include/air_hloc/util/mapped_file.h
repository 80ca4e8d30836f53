// A read-only memory mapping of a whole regular file, guarded against in-place overwrites
// where the kernel allows it (util/mapping_guard.h).
#pragma once

#include <sys/stat.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "air_hloc/util/mapping_guard.h"

namespace air_hloc {

// Opens path read-only, failing for anything but a regular file; the file descriptor, or
// -1 with *error (may be null) naming the path as a `what` ("map file"). O_NONBLOCK: a
// plain open of a FIFO would wait for a writer forever; it has no effect on a regular file.
int OpenRegularFile(const std::string& path, const std::string& what, struct stat* st,
                    std::string* error);

// Unmapped on destruction.
class MappedFile {
 public:
  MappedFile() = default;
  ~MappedFile();
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;

  // Maps the whole file (nothing for an empty one); *error (may be null) as OpenRegularFile.
  bool Open(const std::string& path, const std::string& what, std::string* error);
  // Why the mapping is not protected against an in-place overwrite; empty when it is.
  const std::string& guard_error() const { return guard_error_; }
  const uint8_t* data() const { return static_cast<const uint8_t*>(data_); }
  size_t size() const { return size_; }
  // Paging hints; failures only cost speed or resident memory, so they are ignored.
  void Advise(int advice) const { Advise(0, size_, advice); }
  void Advise(size_t offset, size_t length, int advice) const;  // offset: page multiple
  // CRC-32 (util/byte_io.h) of the first `length` bytes, read through the mapping in
  // windows that are released after use, so that verifying a mapped file never holds all
  // of it.
  uint32_t ChecksumReleasing(size_t length) const;

 private:
  void* data_ = nullptr;
  size_t size_ = 0;
  std::unique_ptr<MappingGuard> guard_;
  std::string guard_error_;
};

}  // namespace air_hloc
