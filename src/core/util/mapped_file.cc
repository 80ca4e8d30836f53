#include "air_hloc/util/mapped_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "air_hloc/util/byte_io.h"

namespace air_hloc {

int OpenRegularFile(const std::string& path, const std::string& what, struct stat* st,
                    std::string* error) {
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY);
  if (fd < 0) {
    if (error) *error = "cannot open " + what + " " + path + ": " + std::strerror(errno);
    return -1;
  }
  if (fstat(fd, st) != 0 || !S_ISREG(st->st_mode)) {
    if (error) *error = "cannot read " + what + " " + path + ": not a regular file";
    close(fd);
    return -1;
  }
  return fd;
}

MappedFile::~MappedFile() {
  guard_.reset();  // first: a lease break must not find the range unmapped
  if (data_ != nullptr && data_ != MAP_FAILED) munmap(data_, size_);
}

bool MappedFile::Open(const std::string& path, const std::string& what, std::string* error) {
  struct stat st;
  const int fd = OpenRegularFile(path, what, &st, error);
  if (fd < 0) return false;
  size_ = static_cast<size_t>(st.st_size);
  if (size_ > 0) {
    data_ = mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd, 0);
    if (data_ == MAP_FAILED) {
      if (error) *error = "cannot map " + path + ": " + std::strerror(errno);
      data_ = nullptr;
      close(fd);
      return false;
    }
    // At once, before any page is read: an in-place overwrite from now on is safe.
    guard_ = MappingGuard::Create(fd, data_, size_, &guard_error_);
  }
  close(fd);
  return true;
}

void MappedFile::Advise(size_t offset, size_t length, int advice) const {
  if (data_ == nullptr || length == 0) return;
  if (guard_) {
    guard_->Advise(offset, length, advice);
  } else {
    madvise(static_cast<char*>(data_) + offset, length, advice);
  }
}

uint32_t MappedFile::ChecksumReleasing(size_t length) const {
  constexpr size_t kWindow = size_t{8} << 20;  // a multiple of any page size
  Advise(MADV_SEQUENTIAL);
  uint32_t crc = Crc32Init();
  for (size_t start = 0; start < length; start += kWindow) {
    const size_t n = std::min(kWindow, length - start);
    crc = Crc32(crc, data() + start, n);
    Advise(start, n, MADV_DONTNEED);  // the pages stay in the page cache
  }
  Advise(MADV_NORMAL);
  return crc;
}

}  // namespace air_hloc
