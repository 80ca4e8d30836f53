// Shared by the command-line tools: load a map and make a localiser on it, reporting
// failures the same way in every tool.
#pragma once

#include <iostream>
#include <memory>
#include <new>
#include <stdexcept>
#include <string>

#include "air_hloc/localiser.h"
#include "air_hloc/map/map_file.h"
#include "air_hloc/pose/trust_model.h"
#include "air_hloc/util/timer.h"

namespace air_hloc {

// 0 on success; otherwise the message went to stderr after `tool_error` (e.g.
// "air_hloc_sweep: error: ") and the result is the exit code: 1 for a map that does not
// load (also for lack of memory), 2 for options the localiser rejects. *load_ms, if given, gets the
// load time.
inline int LoadMapAndLocaliser(const std::string& tool_error, const std::string& map_path,
                               const MapLoadOptions& load_options, const LocaliserOptions& options,
                               Map* map, std::unique_ptr<Localiser>* localiser,
                               double* load_ms = nullptr) {
  std::string error;
  Timer timer;
  if (!ReadMap(map_path, load_options, map, &error)) {
    std::cerr << tool_error << error << "\n";
    return 1;
  }
  if (load_ms) *load_ms = timer.ElapsedMs();
  const std::string warning = UnusableTrustModelWarning(map->trust);
  if (!warning.empty()) {
    // "tool: error: " -> "tool: warning: "
    std::string prefix = tool_error;
    const size_t at = prefix.rfind("error: ");
    if (at != std::string::npos) prefix.replace(at, 7, "warning: ");
    std::cerr << prefix << warning << "\n";
  }
  try {
    *localiser = std::make_unique<Localiser>(*map, options);
  } catch (const std::invalid_argument& e) {
    std::cerr << tool_error << e.what() << "\n";
    return 2;
  } catch (const std::bad_alloc&) {
    std::cerr << tool_error << "out of memory building the localiser on " << map_path << "\n";
    return 1;
  }
  return 0;
}

}  // namespace air_hloc
