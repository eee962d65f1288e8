// SPDX-License-Identifier: MIT
#include "kiloservo/io/flat_toml.hpp"

#include <string>

namespace kiloservo::io {
namespace {

std::string_view trim(std::string_view v) noexcept {
  while (!v.empty() && (v.front() == ' ' || v.front() == '\t')) v.remove_prefix(1);
  while (!v.empty() && (v.back() == ' ' || v.back() == '\t' || v.back() == '\r')) {
    v.remove_suffix(1);
  }
  return v;
}

bool digits(std::string_view v, std::size_t& i) noexcept {
  const std::size_t from = i;
  while (i < v.size() && ((v[i] >= '0' && v[i] <= '9') || (v[i] == '_' && i > from))) ++i;
  return i > from && v[i - 1] != '_';
}

// A TOML decimal number, inf or nan, a boolean, or a one-line string without escapes.
bool plain_value(std::string_view v) noexcept {
  if (v.empty()) return false;
  if (v == "true" || v == "false") return true;
  if (v.size() >= 2 && (v.front() == '"' || v.front() == '\'') && v.back() == v.front()) {
    const std::string_view inner = v.substr(1, v.size() - 2);
    return inner.find(v.front()) == std::string_view::npos &&
           inner.find('\\') == std::string_view::npos;
  }
  std::size_t i = (v[0] == '+' || v[0] == '-') ? 1 : 0;
  if (v.substr(i) == "inf" || v.substr(i) == "nan") return true;
  if (!digits(v, i)) return false;
  if (i < v.size() && v[i] == '.') {
    ++i;
    if (!digits(v, i)) return false;
  }
  if (i < v.size() && (v[i] == 'e' || v[i] == 'E')) {
    ++i;
    if (i < v.size() && (v[i] == '+' || v[i] == '-')) ++i;
    if (!digits(v, i)) return false;
  }
  return i == v.size();
}

// A bare key's characters, and '.' for dotted keys and sub-tables.
bool bare_key_char(char c) noexcept {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
         c == '-' || c == '.';
}

}  // namespace

Error check_flat_toml(std::string_view text, std::string_view source) {
  const std::string src(source);
  Error errors;
  int number = 0;
  std::size_t begin = 0;
  while (begin <= text.size()) {
    std::size_t end = text.find('\n', begin);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(begin, end - begin);
    begin = end + 1;
    ++number;
    const std::string where = src + ":" + std::to_string(number) + ": ";
    // A comment starts at a '#' outside a quoted string.
    std::size_t comment = std::string_view::npos;
    char quote = 0;
    for (std::size_t c = 0; c < line.size() && comment == std::string_view::npos; ++c) {
      if (quote == 0 && line[c] == '#') {
        comment = c;
      } else if (quote == 0 && (line[c] == '"' || line[c] == '\'')) {
        quote = line[c];
      } else if (quote == '"' && line[c] == '\\') {
        ++c;
      } else if (quote != 0 && line[c] == quote) {
        quote = 0;
      }
    }
    std::string_view body = line.substr(0, comment);
    bool bad_char = false;
    for (const char ch : body) {
      const auto u = static_cast<unsigned char>(ch);
      if (u >= 0x80 || (u < 0x20 && ch != '\t' && ch != '\r') || u == 0x7f) bad_char = true;
    }
    if (comment != std::string_view::npos) {
      for (const char ch : line.substr(comment)) {
        const auto u = static_cast<unsigned char>(ch);
        if ((u < 0x20 && ch != '\t' && ch != '\r') || u == 0x7f) bad_char = true;
      }
    }
    if (bad_char) {
      errors.add(where +
                 "a control or non-ASCII character outside a comment: the file must be ASCII text");
      continue;
    }
    std::size_t i = 0;
    while (i < body.size() && (body[i] == ' ' || body[i] == '\t' || body[i] == '\r')) ++i;
    if (i == body.size()) continue;
    std::size_t k = i + (body[i] == '[' ? 1 : 0);
    const std::size_t key_begin = k;
    while (k < body.size() && bare_key_char(body[k])) ++k;
    bool ok = k > key_begin;
    if (ok && body[i] == '[') {
      ok = k < body.size() && body[k] == ']';
      for (std::size_t r = k + 1; ok && r < body.size(); ++r) {
        ok = body[r] == ' ' || body[r] == '\t' || body[r] == '\r';
      }
    } else if (ok) {
      const std::string key(body.substr(key_begin, k - key_begin));
      while (k < body.size() && (body[k] == ' ' || body[k] == '\t')) ++k;
      ok = k < body.size() && body[k] == '=';
      // Every value is a number, a boolean or a one-line string. Anything else (arrays, inline
      // tables, dates, multi-line strings, escapes) is refused here, before toml++ sees it.
      if (ok && !plain_value(trim(body.substr(k + 1)))) {
        errors.add(where + key + " = " + std::string(trim(body.substr(k + 1))) +
                   ": must be a number, true, false or a one-line string");
        continue;
      }
    }
    if (!ok) errors.add(where + "expected 'key = value', '[table]' or a comment");
    if (errors.messages().size() >= 20) break;
  }
  return errors;
}

}  // namespace kiloservo::io
