// SPDX-License-Identifier: MIT
// The calibration file: the camera model `kiloservo calibrate` writes and every command reads
// with --calib. TOML, one key per parameter (DESIGN.md's names):
//   um_per_px_x, um_per_px_y, rotation_deg, skew_deg, k1, principal_point_x, principal_point_y,
//   rms_residual_px, image_width_px, image_height_px   (all required)
//   pitch_x_um, pitch_y_um                             (optional: the pattern calibrated on)
//   [std]                                               (optional: standard deviations, ignored)
// The reader reports every violation, one line each, naming the file, the line, the key, the
// value and the rule: a missing key, a wrong type, a value out of range, an unknown key.
// Set-up code: allocates.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "kiloservo/calib/pattern_calibration.hpp"
#include "kiloservo/calib/telecentric_camera.hpp"
#include "kiloservo/core/expected.hpp"

namespace kiloservo::calib {

struct Calibration {
  CameraParams params;  // distortion_radius_px from the image size
  int image_width_px = 0;
  int image_height_px = 0;
  double rms_residual_px = 0.0;
  double pitch_x_um = 0.0;  // 0: not recorded
  double pitch_y_um = 0.0;
};

// The calibration of a result, for images of width × height, on the given pitch.
Calibration to_calibration(const CalibrationResult& result, int width_px, int height_px,
                           double pitch_x_um, double pitch_y_um);

// The file's text; `result` (may be null) adds the standard deviations and warnings.
std::string calibration_toml(const Calibration& calibration,
                             const CalibrationResult* result = nullptr);

Expected<Calibration> parse_calibration(std::string_view toml_text, std::string_view source);
Expected<Calibration> read_calibration(const std::string& path);
// Atomic: the file appears whole or not at all.
Expected<void> write_calibration(const std::string& path, const Calibration& calibration,
                                 const CalibrationResult* result = nullptr);

}  // namespace kiloservo::calib
