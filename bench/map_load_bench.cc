// Map load time and resident memory against map file size, for a full load and for
// memory-mapped loads with and without the checksum. Run:
//   air_hloc_map_load_bench [--repeats N] [--access-images N] [--cold] MAP...
// Every measurement runs in a fresh child process (this binary re-executed with a hidden
// flag), so that the resident memory is that of one load and nothing is shared between
// runs but the page cache. Each (file, mode) is loaded once untimed first: the numbers are
// warm-cache numbers (the file is in the page cache; a mapped load still has to map its
// pages into the process). With --cold the file's pages are dropped from the page cache
// (posix_fadvise DONTNEED, this file only) before every run instead, so that the load
// reads from the disk. Prints a Markdown table of medians.
#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "air_hloc/map/map_file.h"
#include "air_hloc/util/timer.h"

namespace air_hloc {
namespace {

constexpr char kChildFlag[] = "--measure-child";

struct Mode {
  std::string name;  // as passed to the child
  std::string label;
  MapLoadOptions options;
};

std::vector<Mode> Modes() {
  std::vector<Mode> modes(3);
  modes[0] = {"full", "full copy (verified)", MapLoadOptions()};
  modes[1] = {"mmap", "mmap + checksum", MapLoadOptions()};
  modes[1].options.memory_map = true;
  modes[2] = {"mmap-noverify", "mmap, no checksum", MapLoadOptions()};
  modes[2].options.memory_map = true;
  modes[2].options.verify_checksum = false;
  return modes;
}

// VmRSS, RssAnon, RssFile and VmHWM (peak VmRSS) of this process in kB.
std::map<std::string, double> ReadRss() {
  std::map<std::string, double> rss;
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    for (const char* key : {"VmRSS", "RssAnon", "RssFile", "VmHWM"}) {
      const std::string prefix = std::string(key) + ":";
      if (line.compare(0, prefix.size(), prefix) == 0) {
        rss[key] = std::atof(line.c_str() + prefix.size());
      }
    }
  }
  return rss;
}

// The child: one load, then the first access a query makes (descriptors and 3D ids of
// access_images evenly spaced images), printed as key=value pairs on stdout.
int RunChild(const std::string& mode_name, const std::string& path, int access_images) {
  const std::vector<Mode> modes = Modes();
  const Mode* mode = nullptr;
  for (const Mode& m : modes) {
    if (m.name == mode_name) mode = &m;
  }
  if (mode == nullptr) {
    std::cerr << "air_hloc_map_load_bench: error: unknown mode " << mode_name << "\n";
    return 2;
  }
  const std::map<std::string, double> before = ReadRss();
  Map map;
  std::string error;
  Timer timer;
  if (!ReadMap(path, mode->options, &map, &error)) {
    std::cerr << "air_hloc_map_load_bench: error: " << error << "\n";
    return 1;
  }
  const double load_ms = timer.ElapsedMs();
  const std::map<std::string, double> after = ReadRss();

  // What a query's matching stage reads first.
  timer.Restart();
  DescriptorMatrix scratch;
  double checksum = 0;
  int64_t ids = 0;
  const int n = std::min(access_images, map.NumImages());
  for (int k = 0; k < n; ++k) {
    const int image = static_cast<int>(static_cast<int64_t>(k) * map.NumImages() / n);
    const DescriptorMatrix& d = map.Descriptors(image, &scratch);
    checksum += d.sum();
    const ImageFeatureView view = map.Features(image);
    for (int j = 0; j < view.size; ++j) ids += view.point3d_ids[j];
  }
  const double access_ms = timer.ElapsedMs();
  const std::map<std::string, double> accessed = ReadRss();

  // Validation alone, on pages already mapped (ReadMap ran it once already).
  timer.Restart();
  const bool valid = map.Validate(&error);
  const double validate_ms = timer.ElapsedMs();

  std::printf("load_ms=%.3f access_ms=%.3f validate_ms=%.3f", load_ms, access_ms, validate_ms);
  for (const auto& kv : before) std::printf(" before_%s=%.0f", kv.first.c_str(), kv.second);
  for (const auto& kv : after) std::printf(" after_%s=%.0f", kv.first.c_str(), kv.second);
  for (const auto& kv : accessed) std::printf(" accessed_%s=%.0f", kv.first.c_str(), kv.second);
  std::printf(" images=%d valid=%d sink=%g\n", map.NumImages(), valid ? 1 : 0,
              checksum + static_cast<double>(ids));
  return valid ? 0 : 1;
}

// Runs this binary as a child for one measurement and parses its key=value line.
bool Measure(const std::string& self, const std::string& mode, const std::string& path,
             int access_images, std::map<std::string, double>* values, std::string* error) {
  int fds[2];
  if (pipe(fds) != 0) {
    *error = std::string("pipe: ") + std::strerror(errno);
    return false;
  }
  const std::string access = std::to_string(access_images);
  const pid_t pid = fork();
  if (pid < 0) {
    *error = std::string("fork: ") + std::strerror(errno);
    return false;
  }
  if (pid == 0) {
    dup2(fds[1], STDOUT_FILENO);
    close(fds[0]);
    close(fds[1]);
    const char* argv[] = {self.c_str(), kChildFlag,     mode.c_str(),
                          path.c_str(), access.c_str(), nullptr};
    execv(self.c_str(), const_cast<char* const*>(argv));
    _exit(127);
  }
  close(fds[1]);
  std::string output;
  char buffer[4096];
  ssize_t got;
  while ((got = read(fds[0], buffer, sizeof(buffer))) > 0) output.append(buffer, got);
  close(fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    *error = "the measurement of " + path + " (" + mode + ") failed";
    return false;
  }
  std::istringstream in(output);
  std::string token;
  while (in >> token) {
    const size_t eq = token.find('=');
    if (eq != std::string::npos) (*values)[token.substr(0, eq)] = std::atof(&token[eq + 1]);
  }
  return true;
}

// Drops the file's clean pages from the page cache (affects no other file).
bool DropFromPageCache(const std::string& path, std::string* error) {
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    *error = "cannot open " + path + ": " + std::strerror(errno);
    return false;
  }
  const int rc = posix_fadvise(fd, 0, 0, POSIX_FADV_DONTNEED);
  close(fd);
  if (rc != 0) {
    *error = "posix_fadvise on " + path + ": " + std::strerror(rc);
    return false;
  }
  return true;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int Main(int argc, char** argv) {
  if (argc == 5 && std::strcmp(argv[1], kChildFlag) == 0) {
    return RunChild(argv[2], argv[3], std::atoi(argv[4]));
  }
  CLI::App app{"Map load time and resident memory: full load against memory mapping."};
  std::vector<std::string> maps;
  int repeats = 5, access_images = 10;
  bool cold = false;
  app.add_option("maps", maps, "map files")->required()->check(CLI::ExistingFile);
  app.add_option("--repeats", repeats, "timed loads per file and mode (median reported)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--access-images", access_images,
                 "images whose descriptors and 3D ids are read after the load (first access)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--cold", cold,
               "drop the file from the page cache before every run (no warm-up run): cold-cache "
               "numbers");
  CLI11_PARSE(app, argc, argv);

  // /proc/self/exe: the binary itself, whatever the working folder or PATH.
  const std::string self = "/proc/self/exe";
  std::printf(
      "| images | file (MB) | mode | load (ms) | first access, %d images (ms) | validate "
      "(ms) | VmRSS (MB) | RssAnon (MB) | RssFile (MB) | peak VmHWM (MB) | VmRSS after access "
      "(MB) |\n",
      access_images);
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
  double baseline_mb = 0;
  for (const std::string& path : maps) {
    struct stat st;
    stat(path.c_str(), &st);
    const double file_mb = st.st_size / 1e6;
    for (const Mode& mode : Modes()) {
      std::map<std::string, double> values;
      std::string error;
      // Warm-up: the page cache holds the file for the timed runs.
      if (!cold && !Measure(self, mode.name, path, access_images, &values, &error)) {
        std::cerr << "air_hloc_map_load_bench: error: " << error << "\n";
        return 1;
      }
      std::map<std::string, std::vector<double>> runs;
      for (int r = 0; r < repeats; ++r) {
        values.clear();
        if ((cold && !DropFromPageCache(path, &error)) ||
            !Measure(self, mode.name, path, access_images, &values, &error)) {
          std::cerr << "air_hloc_map_load_bench: error: " << error << "\n";
          return 1;
        }
        for (const auto& kv : values) runs[kv.first].push_back(kv.second);
      }
      auto mb = [&](const std::string& key) { return Median(runs[key]) / 1024.0; };
      baseline_mb = mb("before_VmRSS");
      std::printf(
          "| %.0f | %.1f | %s | %.1f | %.2f | %.2f | %.1f | %.1f | %.1f | %.1f | %.1f |\n",
          Median(runs["images"]), file_mb, mode.label.c_str(), Median(runs["load_ms"]),
          Median(runs["access_ms"]), Median(runs["validate_ms"]), mb("after_VmRSS"),
          mb("after_RssAnon"), mb("after_RssFile"), mb("after_VmHWM"), mb("accessed_VmRSS"));
      std::fflush(stdout);
    }
  }
  std::printf(
      "\nMedians of %d runs per row, each in a fresh process, %s. RSS right after the load "
      "(peak: the process's high-water mark up to then); the process holds %.1f MB before "
      "loading.\n",
      repeats,
      cold ? "the file dropped from the page cache before each (cold cache)"
           : "after one untimed warm-up run (warm page cache)",
      baseline_mb);
  return 0;
}

}  // namespace
}  // namespace air_hloc

int main(int argc, char** argv) { return air_hloc::Main(argc, argv); }
