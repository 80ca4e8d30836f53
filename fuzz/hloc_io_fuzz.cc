// hloc's query-list and results parsers on arbitrary text: they either parse or fail
// with a message, and what they parse is finite and round-trips through the writer.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "air_hloc/dataset/hloc_io.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace air_hloc;
  static const std::string path = fuzz::ScratchPath("hloc.txt");
  static const std::string out_path = fuzz::ScratchPath("hloc_out.txt");
  fuzz::WriteScratch(path, data, size);
  std::string error;

  std::vector<QueryEntry> queries;
  if (ReadQueryList(path, &queries, &error)) {
    for (const QueryEntry& q : queries) {
      AIR_HLOC_FUZZ_CHECK(!q.name.empty());
      AIR_HLOC_FUZZ_CHECK(q.camera.width > 0 && q.camera.height > 0);
      for (double p : q.camera.params) AIR_HLOC_FUZZ_CHECK(std::isfinite(p));
    }
  } else {
    AIR_HLOC_FUZZ_CHECK(!error.empty());
  }
  const std::string line(reinterpret_cast<const char*>(data), size);
  QueryEntry entry;
  error.clear();
  if (!ParseQueryLine(line, &entry, &error)) AIR_HLOC_FUZZ_CHECK(!error.empty());

  std::vector<PoseResult> results;
  error.clear();
  if (!ReadResults(path, &results, &error)) {
    AIR_HLOC_FUZZ_CHECK(!error.empty());
    return 0;
  }
  for (const PoseResult& r : results) {
    AIR_HLOC_FUZZ_CHECK(r.cam_from_world.rotation.coeffs().allFinite());
    AIR_HLOC_FUZZ_CHECK(r.cam_from_world.translation.allFinite());
  }
  AIR_HLOC_FUZZ_CHECK(WriteResults(out_path, results, &error));
  std::vector<PoseResult> again;
  AIR_HLOC_FUZZ_CHECK(ReadResults(out_path, &again, &error));
  AIR_HLOC_FUZZ_CHECK(again.size() == results.size());
  for (size_t i = 0; i < results.size(); ++i) AIR_HLOC_FUZZ_CHECK(again[i].name == results[i].name);
  return 0;
}
