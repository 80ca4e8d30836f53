#include "air_hloc/eval/csv_table.h"

#include <algorithm>
#include <cstdio>
#include <stdexcept>

namespace air_hloc {

CsvTable::CsvTable(const std::string& columns)
    : num_columns_(1 + std::count(columns.begin(), columns.end(), ',')), text_(columns + "\n") {}

void CsvTable::AddRow(const std::vector<std::string>& fields) {
  if (fields.size() != num_columns_) {
    throw std::logic_error("CsvTable: a row of " + std::to_string(fields.size()) +
                           " fields under a header of " + std::to_string(num_columns_));
  }
  for (size_t i = 0; i < fields.size(); ++i) {
    if (i) text_ += ',';
    text_ += fields[i];
  }
  text_ += '\n';
  ++num_rows_;
}

std::string FormatNumber(double value) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", value);
  return buf;
}

}  // namespace air_hloc
