// The per-query CSV log of air_hloc_localise.
#pragma once

#include <string>
#include <vector>

#include "air_hloc/localiser.h"

namespace air_hloc {

// The fixed leading columns; extra columns follow them.
extern const char* const kLocaliseLogHeader;
// The extra columns after kLocaliseLogHeader, with their leading comma.
extern const char* const kLocaliseLogExtraColumns;

// RFC 4180 quoting: wraps in double quotes, doubles inner quotes; newlines become spaces
// so that every row stays on one line.
std::string CsvQuote(const std::string& field);

struct LocaliseLogRow {
  std::string name;
  LocaliseResult result;
};

// Header kLocaliseLogHeader + kLocaliseLogExtraColumns, then one row per query: difficulty
// as easy/medium/hard, success as 1/0, the message always quoted. Written atomically.
bool WriteLocaliseLog(const std::string& path, const std::vector<LocaliseLogRow>& rows,
                      std::string* error);

}  // namespace air_hloc
