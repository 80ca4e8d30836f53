// Small file helpers shared by the IO code.
#pragma once

#include <string>

namespace air_hloc {

// Writes contents to path atomically: a temporary file in the same folder, fsync, rename.
bool WriteFileAtomically(const std::string& path, const std::string& contents, std::string* error);
bool ReadFileToString(const std::string& path, std::string* contents, std::string* error);
bool FileExists(const std::string& path);
std::string JoinPath(const std::string& a, const std::string& b);

}  // namespace air_hloc
