// SPDX-License-Identifier: MIT
// SceneConfig: what the camera simulator renders — the camera, its optics and sensor, and the
// product pattern. Every default is DESIGN.md's default scene; the TOML sections are [camera],
// [optics], [sensor] and [pattern] (bind() lists every key with its range and unit).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "kiloservo/calib/telecentric_camera.hpp"
#include "kiloservo/core/expected.hpp"
#include "kiloservo/io/config_schema.hpp"

namespace kiloservo::sim {

struct CameraConfig {
  int width_px = 619;
  int height_px = 75;
  double fps = 1000.0;
  double exposure_s = 100e-6;
  double um_per_px_x = 3.08;
  double um_per_px_y = 3.08;
  double rotation_deg = 0.0;
  double skew_deg = 0.0;
  double k1 = 0.0;
  std::optional<double> principal_point_x;  // default: the image centre, (width - 1) / 2
  std::optional<double> principal_point_y;  // default: the image centre, (height - 1) / 2
};

struct OpticsConfig {
  double blur_sigma_px = 0.8;  // Gaussian point-spread function
  double vignetting = 0.0;     // relative fall-off at the image corners: 1 - vignetting·(r/R)²
};

struct SensorConfig {
  double read_noise_grey = 2.0;     // σ of additive Gaussian read noise
  double electrons_per_grey = 0.0;  // shot noise: 0 = off, else variance += signal / this
  std::uint64_t seed = 1;           // noise seed; frame k uses stream k
};

struct PatternConfig {
  double feature_width_um = 220.0;
  double feature_height_um = 80.0;
  double pitch_x_um = 240.0;
  double pitch_y_um = 115.0;
  // Product coordinates of feature (0, 0)'s centre relative to the point seen at the principal
  // point when the stage is at (0, 0): half a pitch puts 2 × 8 complete features in the default
  // view.
  double offset_x_um = 120.0;
  double offset_y_um = 57.5;
  double background_grey = 40.0;
  double feature_grey = 200.0;       // below background_grey: dark features on a bright substrate
  double placement_jitter_um = 0.0;  // σ of each feature's placement error (per lattice index)
  double missing_fraction = 0.0;     // fraction of features absent (defects)
  std::uint64_t seed = 1;            // product seed: jitter and defects
};

struct SceneConfig {
  CameraConfig camera;
  OpticsConfig optics;
  SensorConfig sensor;
  PatternConfig pattern;
};

void bind(io::ConfigSchema& schema, SceneConfig& scene);
// Rules that involve more than one field (features must fit their pitch, ...).
Error validate(const SceneConfig& scene);
// The camera model the scene implies (principal point defaulted to the image centre).
calib::CameraParams camera_params(const CameraConfig& camera);

}  // namespace kiloservo::sim
