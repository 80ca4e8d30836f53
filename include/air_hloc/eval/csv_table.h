// A CSV file's text built row by row under one header, so that the header and the rows
// cannot drift apart: a row with another column count is a programmer error.
#pragma once

#include <string>
#include <vector>

namespace air_hloc {

class CsvTable {
 public:
  // columns: the header's names, comma-separated.
  explicit CsvTable(const std::string& columns);

  // Fields already formatted (and quoted where they need it). Throws std::logic_error when
  // their number differs from the header's.
  void AddRow(const std::vector<std::string>& fields);

  int num_rows() const { return num_rows_; }
  const std::string& text() const { return text_; }

 private:
  size_t num_columns_ = 0;
  int num_rows_ = 0;
  std::string text_;
};

// %.6g, the sweep's number format.
std::string FormatNumber(double value);

}  // namespace air_hloc
