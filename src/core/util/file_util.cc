#include "air_hloc/util/file_util.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

namespace air_hloc {
namespace {

std::string ErrnoText() { return std::strerror(errno); }

std::string DirName(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

// Unique per process and call; the random part avoids collisions between processes that
// reuse a pid (containers).
std::string TempName(const std::string& path) {
  static std::atomic<unsigned> counter{0};
  static const unsigned salt = std::random_device{}();
  std::ostringstream name;
  name << path << ".tmp-" << getpid() << "-" << salt << "-" << counter++;
  return name.str();
}

// fsync of the folder makes the rename itself durable.
void SyncDirectory(const std::string& dir) {
  const int fd = open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd >= 0) {
    fsync(fd);
    close(fd);
  }
}

bool WriteAll(int fd, const char* data, size_t size, std::string* error, const std::string& path) {
  while (size > 0) {
    const ssize_t n = write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (error) *error = "cannot write " + path + ": " + ErrnoText();
      return false;
    }
    data += n;
    size -= static_cast<size_t>(n);
  }
  return true;
}

constexpr size_t kBufferSize = 1 << 20;

}  // namespace

AtomicFileWriter::~AtomicFileWriter() { Abort(); }

bool AtomicFileWriter::Open(const std::string& path, std::string* error) {
  Abort();
  if (path.empty()) {
    if (error) *error = "cannot write a file with an empty path";
    return false;
  }
  path_ = path;
  for (int attempt = 0; attempt < 10; ++attempt) {
    temp_path_ = TempName(path);
    // Mode 0666 so the umask applies as it would to a plain open().
    fd_ = open(temp_path_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd_ >= 0) break;
    if (errno != EEXIST) break;
  }
  if (fd_ < 0) {
    if (error) *error = "cannot create " + temp_path_ + " (to write " + path + "): " + ErrnoText();
    temp_path_.clear();
    return false;
  }
  size_ = 0;
  buffer_.clear();
  buffer_.reserve(kBufferSize);
  return true;
}

bool AtomicFileWriter::FlushBuffer(std::string* error) {
  if (buffer_.empty()) return true;
  const bool ok = WriteAll(fd_, buffer_.data(), buffer_.size(), error, temp_path_);
  buffer_.clear();
  return ok;
}

bool AtomicFileWriter::Write(const void* data, size_t size, std::string* error) {
  if (fd_ < 0) {
    if (error) *error = "write to a file that is not open";
    return false;
  }
  const char* bytes = static_cast<const char*>(data);
  if (buffer_.size() + size <= kBufferSize) {
    buffer_.append(bytes, size);
  } else {
    // Large blocks (descriptor arrays) go straight to the file.
    if (!FlushBuffer(error) || !WriteAll(fd_, bytes, size, error, temp_path_)) {
      Abort();
      return false;
    }
  }
  size_ += size;
  return true;
}

bool AtomicFileWriter::Commit(std::string* error) {
  if (fd_ < 0) {
    if (error) *error = "commit of a file that is not open";
    return false;
  }
  if (!FlushBuffer(error)) {
    Abort();
    return false;
  }
  if (fsync(fd_) != 0) {
    if (error) *error = "cannot sync " + temp_path_ + ": " + ErrnoText();
    Abort();
    return false;
  }
  const int rc = close(fd_);
  fd_ = -1;
  if (rc != 0) {
    if (error) *error = "cannot close " + temp_path_ + ": " + ErrnoText();
    Abort();
    return false;
  }
  if (rename(temp_path_.c_str(), path_.c_str()) != 0) {
    if (error) *error = "cannot rename " + temp_path_ + " to " + path_ + ": " + ErrnoText();
    Abort();
    return false;
  }
  temp_path_.clear();
  SyncDirectory(DirName(path_));
  return true;
}

void AtomicFileWriter::Abort() {
  if (fd_ >= 0) {
    close(fd_);
    fd_ = -1;
  }
  if (!temp_path_.empty()) {
    unlink(temp_path_.c_str());
    temp_path_.clear();
  }
  buffer_.clear();
  size_ = 0;
}

bool WriteFileAtomically(const std::string& path, const std::string& contents, std::string* error) {
  AtomicFileWriter writer;
  return writer.Open(path, error) && writer.Write(contents.data(), contents.size(), error) &&
         writer.Commit(error);
}

bool ReadFileToString(const std::string& path, std::string* contents, std::string* error) {
  struct stat st;
  if (stat(path.c_str(), &st) != 0) {
    if (error) *error = "cannot open " + path + ": " + ErrnoText();
    return false;
  }
  if (!S_ISREG(st.st_mode)) {
    if (error) *error = "cannot read " + path + ": not a regular file";
    return false;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    if (error) *error = "cannot open " + path + ": " + ErrnoText();
    return false;
  }
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) {
    if (error) *error = "cannot read " + path;
    return false;
  }
  *contents = buffer.str();
  return true;
}

bool FileExists(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

bool DirectoryExists(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

bool MakeDirectories(const std::string& path, std::string* error) {
  if (path.empty()) {
    if (error) *error = "cannot create a directory with an empty path";
    return false;
  }
  if (DirectoryExists(path)) return true;
  const std::string parent = DirName(path);
  if (parent != path && parent != "." && parent != "/" && !MakeDirectories(parent, error)) {
    return false;
  }
  if (mkdir(path.c_str(), 0777) != 0 && errno != EEXIST) {
    if (error) *error = "cannot create directory " + path + ": " + ErrnoText();
    return false;
  }
  if (!DirectoryExists(path)) {
    if (error) *error = "cannot create directory " + path + ": a file of that name exists";
    return false;
  }
  return true;
}

std::string JoinPath(const std::string& a, const std::string& b) {
  if (a.empty()) return b;
  if (b.empty()) return a;
  if (b.front() == '/') return b;
  if (a.back() == '/') return a + b;
  return a + "/" + b;
}

}  // namespace air_hloc
