// SPDX-License-Identifier: MIT
#include "kiloservo/io/csv.hpp"

#include <charconv>
#include <string>
#include <system_error>

#include "kiloservo/io/image_file.hpp"

namespace kiloservo::io {

std::optional<std::size_t> CsvTable::column(std::string_view name) const noexcept {
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (columns[i] == name) return i;
  }
  return std::nullopt;
}

namespace {

std::string_view trim(std::string_view s) noexcept {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

// The value as a message shows it: quoted, printable, at most 40 characters.
std::string quote(std::string_view s) {
  std::string out = "'";
  const std::size_t n = s.size() < 40 ? s.size() : 40;
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    out += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  if (s.size() > n) out += "...";
  return out + "'";
}

class Collector {
 public:
  void add(std::string message) {
    if (errors_.messages().size() < kCsvMaxMessages) {
      errors_.add(std::move(message));
    } else {
      ++dropped_;
    }
  }
  [[nodiscard]] bool empty() const noexcept { return errors_.empty(); }
  Error finish(std::string_view source) {
    if (dropped_ > 0) {
      errors_.add(std::string(source) + ": and " + std::to_string(dropped_) + " more errors");
    }
    return std::move(errors_);
  }

 private:
  Error errors_;
  std::size_t dropped_ = 0;
};

template <typename F>
void for_each_cell(std::string_view line, F&& f) {
  std::size_t index = 0;
  while (true) {
    const std::size_t comma = line.find(',');
    f(index++, trim(line.substr(0, comma)));
    if (comma == std::string_view::npos) break;
    line.remove_prefix(comma + 1);
  }
}

}  // namespace

Expected<CsvTable> parse_csv(std::string_view text, std::string_view source) {
  const std::string src(source);
  CsvTable table;
  Collector errors;
  bool have_header = false;
  std::size_t line_number = 0;
  while (!text.empty()) {
    const std::size_t end = text.find('\n');
    std::string_view line = text.substr(0, end);
    text.remove_prefix(end == std::string_view::npos ? text.size() : end + 1);
    ++line_number;
    const std::string_view content = trim(line);
    if (content.empty() || content.front() == '#') continue;
    const std::string where = src + ":" + std::to_string(line_number) + ": ";
    if (!have_header) {
      have_header = true;
      for_each_cell(content, [&](std::size_t i, std::string_view name) {
        if (name.empty()) {
          errors.add(where + "header column " + std::to_string(i + 1) + " has no name");
        } else if (table.column(name)) {
          errors.add(where + "header column " + std::to_string(i + 1) + " " + quote(name) +
                     " repeats an earlier column");
        }
        table.columns.emplace_back(name);
      });
      continue;
    }
    CsvTable::Row row{line_number, std::vector<std::optional<double>>(table.columns.size())};
    std::size_t cells = 0;
    for_each_cell(content, [&](std::size_t i, std::string_view cell) {
      cells = i + 1;
      if (i >= table.columns.size() || cell.empty()) return;
      const std::string column = "column " + std::to_string(i + 1) + " (" + table.columns[i] + ")";
      std::string_view digits = cell;
      if (digits.size() > 1 && digits.front() == '+' && digits[1] != '-') digits.remove_prefix(1);
      double value = 0.0;
      const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
      if (ec == std::errc::result_out_of_range) {
        errors.add(where + column + ": " + quote(cell) + " is out of the range of a double");
      } else if (ec != std::errc{} || ptr != digits.data() + digits.size()) {
        errors.add(where + column + ": " + quote(cell) + " is not a number");
      } else {
        row.cells[i] = value;
      }
    });
    if (cells > table.columns.size()) {
      errors.add(where + std::to_string(cells) + " cells, but the header names only " +
                 std::to_string(table.columns.size()) + " columns");
    }
    table.rows.push_back(std::move(row));
  }
  if (!have_header) errors.add(src + ": no header line (the column names, e.g. t,position)");
  if (!errors.empty()) return errors.finish(src);
  return table;
}

Expected<CsvTable> read_csv(const std::string& path) {
  auto bytes = read_file_bytes(path);
  if (!bytes) return bytes.error();
  return parse_csv(std::string_view(reinterpret_cast<const char*>(bytes->data()), bytes->size()),
                   path);
}

}  // namespace kiloservo::io
