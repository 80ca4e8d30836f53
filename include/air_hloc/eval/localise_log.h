// The per-query CSV log of air_hloc_localise.
#pragma once

#include <string>
#include <vector>

#include "air_hloc/localiser.h"

namespace air_hloc {

// The fixed leading columns; extra columns follow them.
extern const char* const kLocaliseLogHeader;

struct LocaliseLogRow {
  std::string name;
  LocaliseResult result;
};

// Written atomically.
bool WriteLocaliseLog(const std::string& path, const std::vector<LocaliseLogRow>& rows,
                      std::string* error);

}  // namespace air_hloc
