// SPDX-License-Identifier: MIT
// ConfigSchema: binds the fields of kiloservo's config structs to keys of a TOML file.
//
// Each module describes its own section ("camera.width_px" → SensorConfig::width_px, with its
// range and a one-line doc); the schema then applies a TOML document over the defaults already
// in the structs, so a file overrides only the keys it names. Every violation is reported, one
// line each, naming the input, the key, the value and the rule:
//   scene.toml:4: camera.width_px = 0: must be in [8, 16384]
//   scene.toml:7: unknown key 'optics.blur_sigma' (did you mean 'optics.blur_sigma_px'?)
// Nothing is changed unless the whole document is valid. to_toml() prints the complete file
// with the current values: the embedded default is `kiloservo config` on a fresh program.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "kiloservo/core/expected.hpp"

namespace kiloservo::io {

// A closed or half-open numeric range for a field.
struct Bounds {
  double min = -1e300;
  double max = 1e300;
  bool min_open = false;  // true: min itself is not allowed
  bool max_open = false;

  [[nodiscard]] bool contains(double v) const noexcept {
    return (min_open ? v > min : v >= min) && (max_open ? v < max : v <= max);
  }
  [[nodiscard]] std::string describe() const;
};

class ConfigSchema {
 public:
  void add(std::string key, double* field, Bounds bounds, std::string doc);
  void add(std::string key, int* field, Bounds bounds, std::string doc);
  void add(std::string key, std::uint64_t* field, std::string doc);
  void add(std::string key, bool* field, std::string doc);
  void add(std::string key, std::string* field, std::vector<std::string> choices, std::string doc);
  // A field whose absence means "derived from others" (e.g. the principal point: image centre).
  void add(std::string key, std::optional<double>* field, Bounds bounds, std::string doc);

  // Applies a TOML document; `source` names it in messages. All-or-nothing.
  Expected<void> apply(std::string_view toml_text, std::string_view source);
  // The whole schema as a TOML document with the current values and docs.
  [[nodiscard]] std::string to_toml() const;
  [[nodiscard]] std::vector<std::string> keys() const;

 private:
  struct Choice {
    std::string* field;
    std::vector<std::string> choices;
  };
  struct OptionalDouble {
    std::optional<double>* field;
  };
  using Target = std::variant<double*, int*, std::uint64_t*, bool*, Choice, OptionalDouble>;
  struct Field {
    std::string key;
    Target target;
    Bounds bounds;
    std::string doc;
  };
  const Field* find(std::string_view key) const;
  std::vector<Field> fields_;
};

// Formats a double the way the config file and messages show it (shortest round-trip form).
std::string format_number(double value);

// Adds "WHAT = VALUE: RULE" to `errors` when `value` is not finite or outside `bounds`: the one
// range check of every module's validate().
void check_bounds(Error& errors, std::string_view what, double value, const Bounds& bounds);

}  // namespace kiloservo::io
