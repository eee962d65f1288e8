// SPDX-License-Identifier: MIT
#include "kiloservo/calib/calibration_file.hpp"

#include <toml++/toml.h>
#include <cmath>
#include <set>

#include "kiloservo/io/atomic_file.hpp"
#include "kiloservo/io/config_schema.hpp"
#include "kiloservo/io/flat_toml.hpp"
#include "kiloservo/io/image_file.hpp"

namespace kiloservo::calib {
namespace {

struct Key {
  const char* name;
  bool required;
  bool integer;
  double min;
  double max;
  bool min_open;
  const char* rule;
};

constexpr Key kKeys[] = {
    {"um_per_px_x", true, false, 0, 1e6, true, "must be > 0"},
    {"um_per_px_y", true, false, 0, 1e6, true, "must be > 0"},
    {"rotation_deg", true, false, -180, 180, false, "must be in [-180, 180]"},
    {"skew_deg", true, false, -10, 10, false, "must be in [-10, 10]"},
    {"k1", true, false, -0.3, 0.3, false, "must be in [-0.3, 0.3]"},
    {"principal_point_x", true, false, -1e6, 1e6, false, "must be in [-1e6, 1e6]"},
    {"principal_point_y", true, false, -1e6, 1e6, false, "must be in [-1e6, 1e6]"},
    {"rms_residual_px", true, false, 0, 1e6, false, "must be >= 0"},
    {"image_width_px", true, true, 3, 65536, false, "must be an integer in [3, 65536]"},
    {"image_height_px", true, true, 3, 65536, false, "must be an integer in [3, 65536]"},
    {"pitch_x_um", false, false, 0, 1e7, true, "must be > 0"},
    {"pitch_y_um", false, false, 0, 1e7, true, "must be > 0"},
};

std::string format_value(const toml::node& node) {
  if (const auto* s = node.as_string()) return "\"" + s->get() + "\"";
  if (const auto* f = node.as_floating_point()) return io::format_number(f->get());
  if (const auto* i = node.as_integer()) return std::to_string(i->get());
  if (const auto* b = node.as_boolean()) return b->get() ? "true" : "false";
  if (node.is_table()) return "a table";
  if (node.is_array()) return "an array";
  return "a value";
}

void line(std::string& out, const char* key, double value) {
  out += key;
  out += " = ";
  out += io::format_number(value);
  out += '\n';
}

}  // namespace

Calibration to_calibration(const CalibrationResult& result, int width_px, int height_px,
                           double pitch_x_um, double pitch_y_um) {
  Calibration c;
  c.params = result.params;
  c.params.distortion_radius_px = TelecentricCamera::diagonal_radius_px(width_px, height_px);
  c.image_width_px = width_px;
  c.image_height_px = height_px;
  c.rms_residual_px = result.rms_residual_px;
  c.pitch_x_um = pitch_x_um;
  c.pitch_y_um = pitch_y_um;
  return c;
}

std::string calibration_toml(const Calibration& c, const CalibrationResult* result) {
  std::string out = "# kiloservo camera calibration (telecentric model, DESIGN.md conventions)\n";
  if (result != nullptr) {
    for (const auto& w : result->warnings) out += "# warning: " + w + '\n';
    out += "# " + std::to_string(result->points) + " features, " +
           std::to_string(result->rejected) + " off the lattice\n";
  }
  const CameraParams& p = c.params;
  line(out, "um_per_px_x", p.um_per_px_x);
  line(out, "um_per_px_y", p.um_per_px_y);
  line(out, "rotation_deg", p.rotation_deg);
  line(out, "skew_deg", p.skew_deg);
  line(out, "k1", p.k1);
  line(out, "principal_point_x", p.principal_point_px.x);
  line(out, "principal_point_y", p.principal_point_px.y);
  line(out, "rms_residual_px", c.rms_residual_px);
  out += "image_width_px = " + std::to_string(c.image_width_px) + '\n';
  out += "image_height_px = " + std::to_string(c.image_height_px) + '\n';
  if (c.pitch_x_um > 0) line(out, "pitch_x_um", c.pitch_x_um);
  if (c.pitch_y_um > 0) line(out, "pitch_y_um", c.pitch_y_um);
  if (result != nullptr) {
    const ParameterStd& s = result->std;
    out += "\n[std]  # standard deviations from the covariance; 0: held fixed\n";
    line(out, "um_per_px_x", s.um_per_px_x);
    line(out, "um_per_px_y", s.um_per_px_y);
    line(out, "rotation_deg", s.rotation_deg);
    line(out, "skew_deg", s.skew_deg);
    line(out, "k1", s.k1);
    line(out, "principal_point_x", s.principal_point_x);
    line(out, "principal_point_y", s.principal_point_y);
  }
  return out;
}

Expected<Calibration> parse_calibration(std::string_view text, std::string_view source) {
  const std::string src(source);
  // The file is flat: each line blank, a comment, `[table]` or `key = value` with a bare key, in
  // ASCII outside comments. Checking that first also keeps toml++ 3.x away from inputs its parser
  // mishandles (found by tests/fuzz/calib_file_fuzz.cpp): some non-ASCII whitespace reaches an
  // unreachable branch, and odd table headers ("[*[", a NUL) trip its internal assertions.
  if (Error shape = io::check_flat_toml(text, src); !shape.empty()) return shape;
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    return Error(src + ":" + std::to_string(e.source().begin.line) + ": " +
                 std::string(e.description()));
  }
  Error errors;
  double values[std::size(kKeys)] = {};
  bool present[std::size(kKeys)] = {};
  std::set<std::string> known;
  for (std::size_t k = 0; k < std::size(kKeys); ++k) {
    const Key& key = kKeys[k];
    known.insert(key.name);
    const toml::node* node = root.get(key.name);
    if (node == nullptr) {
      if (key.required) errors.add(src + ": missing key '" + key.name + "'");
      continue;
    }
    const std::string where = src + ":" + std::to_string(node->source().begin.line) + ": " +
                              key.name + " = " + format_value(*node) + ": ";
    double v = 0.0;
    if (const auto* i = node->as_integer()) {
      v = static_cast<double>(i->get());
    } else if (const auto* f = node->as_floating_point(); f != nullptr && !key.integer) {
      v = f->get();
    } else {
      errors.add(where + (key.integer ? "must be an integer" : "must be a number"));
      continue;
    }
    const bool low_ok = key.min_open ? v > key.min : v >= key.min;
    if (!(std::isfinite(v) && low_ok && v <= key.max)) {
      errors.add(where + key.rule);
      continue;
    }
    values[k] = v;
    present[k] = true;
  }
  for (const auto& [name, node] : root) {
    const std::string n(name.str());
    if (n == "std" && node.is_table()) continue;
    if (known.count(n) == 0) {
      errors.add(src + ":" + std::to_string(node.source().begin.line) + ": unknown key '" + n +
                 "'");
    }
  }
  if (!errors.empty()) return errors;
  Calibration c;
  CameraParams& p = c.params;
  p.um_per_px_x = values[0];
  p.um_per_px_y = values[1];
  p.rotation_deg = values[2];
  p.skew_deg = values[3];
  p.k1 = values[4];
  p.principal_point_px = {values[5], values[6]};
  c.rms_residual_px = values[7];
  c.image_width_px = static_cast<int>(values[8]);
  c.image_height_px = static_cast<int>(values[9]);
  c.pitch_x_um = present[10] ? values[10] : 0.0;
  c.pitch_y_um = present[11] ? values[11] : 0.0;
  p.distortion_radius_px =
      TelecentricCamera::diagonal_radius_px(c.image_width_px, c.image_height_px);
  if (auto camera = TelecentricCamera::create(p); !camera) {
    Error named;
    for (const auto& m : camera.error().messages()) named.add(src + ": " + m);
    return named;
  }
  return c;
}

Expected<Calibration> read_calibration(const std::string& path) {
  auto bytes = io::read_file_bytes(path);
  if (!bytes) return bytes.error();
  return parse_calibration({reinterpret_cast<const char*>(bytes->data()), bytes->size()}, path);
}

Expected<void> write_calibration(const std::string& path, const Calibration& calibration,
                                 const CalibrationResult* result) {
  return io::write_file_atomically(path, calibration_toml(calibration, result));
}

}  // namespace kiloservo::calib
