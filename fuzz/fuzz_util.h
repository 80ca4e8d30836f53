// Shared by the fuzz targets: the readers under test take paths, so each input goes
// through one scratch file per process (in /dev/shm when there is one: no disk writes).
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

namespace air_hloc {
namespace fuzz {

// Removed when the fuzzer exits (libFuzzer ends a timed run with exit()).
inline std::string ScratchPath(const std::string& name) {
  static std::vector<std::string> paths;
  static const bool registered = std::atexit([] {
                                   for (const std::string& path : paths) std::remove(path.c_str());
                                 }) == 0;
  (void)registered;
  const std::string dir = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
  paths.push_back(dir + "/air_hloc_fuzz_" + std::to_string(getpid()) + "_" + name);
  return paths.back();
}

inline void WriteScratch(const std::string& path, const uint8_t* data, size_t size) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
}

// Aborts (a finding) when an invariant the target checks does not hold.
#define AIR_HLOC_FUZZ_CHECK(condition)                                                   \
  do {                                                                                   \
    if (!(condition)) {                                                                  \
      fprintf(stderr, "%s:%d: fuzz check failed: %s\n", __FILE__, __LINE__, #condition); \
      abort();                                                                           \
    }                                                                                    \
  } while (0)

}  // namespace fuzz
}  // namespace air_hloc
