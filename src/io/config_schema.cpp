// SPDX-License-Identifier: MIT
#include "kiloservo/io/config_schema.hpp"

#include "kiloservo/io/flat_toml.hpp"

#include <toml++/toml.h>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>

namespace kiloservo::io {

std::string format_number(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  std::string s(buffer, result.ptr);
  // TOML floats need a '.', 'e' or 'inf'/'nan'; make integral values read back as floats.
  if (s.find_first_of(".en") == std::string::npos) s += ".0";
  return s;
}

void check_bounds(Error& errors, std::string_view what, double value, const Bounds& bounds) {
  if (std::isfinite(value) && bounds.contains(value)) return;
  char shown[32];
  std::snprintf(shown, sizeof shown, "%g", value);
  errors.add(std::string(what) + " = " + shown + ": " + bounds.describe());
}

std::string Bounds::describe() const {
  const bool has_min = min > -1e299;
  const bool has_max = max < 1e299;
  auto num = [](double v) {
    std::string s = format_number(v);
    if (s.size() > 2 && s.ends_with(".0")) s.resize(s.size() - 2);
    return s;
  };
  if (has_min && has_max) {
    return std::string("must be in ") + (min_open ? "(" : "[") + num(min) + ", " + num(max) +
           (max_open ? ")" : "]");
  }
  if (has_min) return std::string("must be ") + (min_open ? "> " : ">= ") + num(min);
  if (has_max) return std::string("must be ") + (max_open ? "< " : "<= ") + num(max);
  return "must be a finite number";
}

void ConfigSchema::add(std::string key, double* field, Bounds bounds, std::string doc) {
  fields_.push_back({std::move(key), field, bounds, std::move(doc)});
}
void ConfigSchema::add(std::string key, int* field, Bounds bounds, std::string doc) {
  fields_.push_back({std::move(key), field, bounds, std::move(doc)});
}
void ConfigSchema::add(std::string key, std::uint64_t* field, std::string doc) {
  fields_.push_back({std::move(key), field, Bounds{0}, std::move(doc)});
}
void ConfigSchema::add(std::string key, bool* field, std::string doc) {
  fields_.push_back({std::move(key), field, Bounds{}, std::move(doc)});
}
void ConfigSchema::add(std::string key, std::string* field, std::vector<std::string> choices,
                       std::string doc) {
  fields_.push_back({std::move(key), Choice{field, std::move(choices)}, Bounds{}, std::move(doc)});
}
void ConfigSchema::add(std::string key, std::optional<double>* field, Bounds bounds,
                       std::string doc) {
  fields_.push_back({std::move(key), OptionalDouble{field}, bounds, std::move(doc)});
}

const ConfigSchema::Field* ConfigSchema::find(std::string_view key) const {
  for (const auto& f : fields_) {
    if (f.key == key) return &f;
  }
  return nullptr;
}

std::vector<std::string> ConfigSchema::keys() const {
  std::vector<std::string> out;
  for (const auto& f : fields_) out.push_back(f.key);
  return out;
}

namespace {

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0U : 1U)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

std::string node_text(const toml::node& node) {
  if (auto v = node.value_exact<double>()) return format_number(*v);
  if (auto v = node.value_exact<std::int64_t>()) return std::to_string(*v);
  if (auto v = node.value_exact<bool>()) return *v ? "true" : "false";
  if (auto v = node.value_exact<std::string>()) return "\"" + *v + "\"";
  if (node.is_table()) return "a table";
  if (node.is_array()) return "an array";
  return "a date or time";
}

}  // namespace

Expected<void> ConfigSchema::apply(std::string_view toml_text, std::string_view source) {
  const std::string src(source);
  if (Error shape = check_flat_toml(toml_text, source); !shape.empty()) return shape;
  toml::table root;
  try {
    root = toml::parse(toml_text, source);
  } catch (const toml::parse_error& e) {
    return Error(src + ":" + std::to_string(e.source().begin.line) +
                 ": not valid TOML: " + std::string(e.description()));
  }

  std::vector<std::pair<std::int64_t, std::string>> found;  // (line, message), sorted at the end
  struct Collector {
    std::vector<std::pair<std::int64_t, std::string>>& out;
    std::int64_t line = 0;
    void add(std::string m) { out.emplace_back(line, std::move(m)); }
  } errors{found};
  // Staged assignments: applied only when the whole document is valid.
  std::vector<std::function<void()>> assignments;

  std::function<void(const toml::table&, const std::string&)> walk =
      [&](const toml::table& table, const std::string& prefix) {
        for (auto&& [k, entry] : table) {
          const toml::node& node = entry;  // a plain reference: lambdas below capture it
          const std::string key =
              prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
          const std::string where = src + ":" + std::to_string(node.source().begin.line) + ": ";
          errors.line = static_cast<std::int64_t>(node.source().begin.line);
          const Field* field = find(key);
          if (field == nullptr) {
            if (const toml::table* sub = node.as_table()) {
              const bool is_section =
                  std::any_of(fields_.begin(), fields_.end(),
                              [&](const Field& f) { return f.key.starts_with(key + "."); });
              if (is_section) {
                walk(*sub, key);
                continue;
              }
            }
            std::string best;
            std::size_t best_distance = 4;
            for (const auto& f : fields_) {
              const std::size_t d = edit_distance(key, f.key);
              if (d < best_distance) {
                best_distance = d;
                best = f.key;
              }
            }
            errors.add(where + "unknown key '" + key + "'" +
                       (best.empty() ? std::string() : " (did you mean '" + best + "'?)"));
            continue;
          }
          const std::string shown = key + " = " + node_text(node);
          std::visit(
              [&](auto target) {
                using T = decltype(target);
                if constexpr (std::is_same_v<T, bool*>) {
                  auto v = node.value_exact<bool>();
                  if (!v) return errors.add(where + shown + ": must be true or false");
                  assignments.emplace_back([target, b = *v] { *target = b; });
                } else if constexpr (std::is_same_v<T, Choice>) {
                  auto v = node.value_exact<std::string>();
                  std::string list;
                  for (const auto& c : target.choices)
                    list += (list.empty() ? "" : ", ") + ("\"" + c + "\"");
                  if (!v || std::find(target.choices.begin(), target.choices.end(), *v) ==
                                target.choices.end()) {
                    return errors.add(where + shown + ": must be one of " + list);
                  }
                  assignments.emplace_back([f = target.field, s = *v] { *f = s; });
                } else {
                  const bool integral =
                      std::is_same_v<T, int*> || std::is_same_v<T, std::uint64_t*>;
                  double value = 0.0;
                  if (auto i = node.value_exact<std::int64_t>()) {
                    value = static_cast<double>(*i);
                  } else if (auto d = node.value_exact<double>(); d && !integral) {
                    value = *d;
                  } else {
                    return errors.add(where + shown + ": must be " +
                                      (integral ? "an integer" : "a number"));
                  }
                  if (!std::isfinite(value) || !field->bounds.contains(value)) {
                    return errors.add(where + shown + ": " + field->bounds.describe());
                  }
                  if constexpr (std::is_same_v<T, double*>) {
                    assignments.emplace_back([target, value] { *target = value; });
                  } else if constexpr (std::is_same_v<T, int*>) {
                    assignments.emplace_back(
                        [target, value] { *target = static_cast<int>(value); });
                  } else if constexpr (std::is_same_v<T, std::uint64_t*>) {
                    const auto i = *node.value_exact<std::int64_t>();
                    if (i < 0) return errors.add(where + shown + ": must be >= 0");
                    assignments.emplace_back(
                        [target, i] { *target = static_cast<std::uint64_t>(i); });
                  } else {
                    assignments.emplace_back([f = target.field, value] { *f = value; });
                  }
                }
              },
              field->target);
        }
      };
  walk(root, "");
  if (!found.empty()) {
    // toml++ visits keys in sorted order; report in the file's order.
    std::stable_sort(found.begin(), found.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    Error all;
    for (auto& [line, message] : found) all.add(std::move(message));
    return all;
  }
  for (auto& assign : assignments) assign();
  return {};
}

std::string ConfigSchema::to_toml() const {
  std::string out;
  std::string section;
  for (const auto& f : fields_) {
    const auto dot = f.key.rfind('.');
    const std::string sec = dot == std::string::npos ? "" : f.key.substr(0, dot);
    const std::string name = dot == std::string::npos ? f.key : f.key.substr(dot + 1);
    if (sec != section) {
      if (!out.empty()) out += '\n';
      out += '[';
      out += sec;
      out += "]\n";
      section = sec;
    }
    std::string value;
    bool commented = false;
    std::visit(
        [&](auto target) {
          using T = decltype(target);
          if constexpr (std::is_same_v<T, double*>)
            value = format_number(*target);
          else if constexpr (std::is_same_v<T, int*>)
            value = std::to_string(*target);
          else if constexpr (std::is_same_v<T, std::uint64_t*>)
            value = std::to_string(*target);
          else if constexpr (std::is_same_v<T, bool*>)
            value = *target ? "true" : "false";
          else if constexpr (std::is_same_v<T, Choice>)
            value = "\"" + *target.field + "\"";
          else {
            commented = !target.field->has_value();
            value = commented ? "0.0" : format_number(**target.field);
          }
        },
        f.target);
    std::string line = commented ? "# " : "";
    line += name;
    line += " = ";
    line += value;
    if (line.size() < 34) line.resize(34, ' ');
    out += line + "  # " + f.doc + "\n";
  }
  return out;
}

}  // namespace kiloservo::io
