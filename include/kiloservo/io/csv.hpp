// SPDX-License-Identifier: MIT
// CsvTable: a small numeric CSV reader for kiloservo's inputs (via points, logs read back).
//
// The first non-blank, non-comment line is the header (column names, trimmed, unique); each
// further line is a row of numbers. An empty cell, or a missing trailing one, is absent
// (std::nullopt); "nan" and "inf" parse as numbers (range checks are the caller's). Lines that
// are blank or start with '#' are skipped; CRLF is accepted; quoting is not (this is not a text
// format). Every violation is reported, one line each, naming the file, line, column and value:
//   points.csv:4: column 2 (position): 'abc' is not a number
// Set-up only: it allocates.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "kiloservo/core/expected.hpp"

namespace kiloservo::io {

struct CsvTable {
  struct Row {
    std::size_t line = 0;                      // 1-based line in the input
    std::vector<std::optional<double>> cells;  // one per column
  };
  std::vector<std::string> columns;
  std::vector<Row> rows;

  // Index of the column named `name`, if any.
  [[nodiscard]] std::optional<std::size_t> column(std::string_view name) const noexcept;
};

// At most this many messages are listed; the rest are counted in one last line.
inline constexpr std::size_t kCsvMaxMessages = 50;

// `source` names the input in messages (a file name, or "<stdin>").
Expected<CsvTable> parse_csv(std::string_view text, std::string_view source);
Expected<CsvTable> read_csv(const std::string& path);

}  // namespace kiloservo::io
