// Small file helpers shared by the IO code.
#pragma once

#include <cstddef>
#include <string>

namespace air_hloc {

// Writes contents to path atomically: a temporary file in the same folder, fsync, rename.
// Readers see either the old file or the complete new one, never a partial write.
bool WriteFileAtomically(const std::string& path, const std::string& contents, std::string* error);
bool ReadFileToString(const std::string& path, std::string* contents, std::string* error);
// True for an existing regular file (or a link to one).
bool FileExists(const std::string& path);
// True for an existing directory (or a link to one).
bool DirectoryExists(const std::string& path);
// Creates path and its missing parents; true if it exists as a directory afterwards.
bool MakeDirectories(const std::string& path, std::string* error);
std::string JoinPath(const std::string& a, const std::string& b);

// Streams a large file atomically (the map file) without building it in memory: data goes
// to a temporary file next to path; Commit() fsyncs and renames it into place. Destroying
// an uncommitted writer removes the temporary file.
class AtomicFileWriter {
 public:
  AtomicFileWriter() = default;
  ~AtomicFileWriter();
  AtomicFileWriter(const AtomicFileWriter&) = delete;
  AtomicFileWriter& operator=(const AtomicFileWriter&) = delete;

  bool Open(const std::string& path, std::string* error);
  bool Write(const void* data, size_t size, std::string* error);
  // Bytes written so far.
  size_t Size() const { return size_; }
  bool Commit(std::string* error);
  // Closes and removes the temporary file (also done by the destructor).
  void Abort();

 private:
  bool FlushBuffer(std::string* error);

  std::string path_;
  std::string temp_path_;
  int fd_ = -1;
  size_t size_ = 0;
  std::string buffer_;
};

}  // namespace air_hloc
