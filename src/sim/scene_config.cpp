// SPDX-License-Identifier: MIT
#include "kiloservo/sim/scene_config.hpp"

#include <algorithm>
#include <cmath>

namespace kiloservo::sim {

void bind(io::ConfigSchema& s, SceneConfig& scene) {
  using io::Bounds;
  auto& c = scene.camera;
  s.add("camera.width_px", &c.width_px, Bounds{8, 16384}, "image width in pixels");
  s.add("camera.height_px", &c.height_px, Bounds{8, 16384}, "image height in pixels");
  s.add("camera.fps", &c.fps, Bounds{0, 100000, true}, "frame rate in frames per second");
  s.add("camera.exposure_s", &c.exposure_s, Bounds{0, 1}, "exposure time in seconds (motion blur)");
  s.add("camera.um_per_px_x", &c.um_per_px_x, Bounds{0, 1000, true},
        "µm per pixel along the product's x");
  s.add("camera.um_per_px_y", &c.um_per_px_y, Bounds{0, 1000, true},
        "µm per pixel along the product's y");
  s.add("camera.rotation_deg", &c.rotation_deg, Bounds{-180, 180},
        "angle of the product's +x axis in the image");
  s.add("camera.skew_deg", &c.skew_deg, Bounds{-10, 10},
        "tilt of the product's +y axis towards +x");
  s.add("camera.k1", &c.k1, Bounds{-0.3, 0.3},
        "radial distortion, u = c + (q-c)(1 + k1 |q-c|^2/R^2)");
  s.add("camera.principal_point_x", &c.principal_point_x, Bounds{-1e6, 1e6},
        "px; default: image centre");
  s.add("camera.principal_point_y", &c.principal_point_y, Bounds{-1e6, 1e6},
        "px; default: image centre");
  auto& o = scene.optics;
  s.add("optics.blur_sigma_px", &o.blur_sigma_px, Bounds{0, 20}, "Gaussian blur sigma in pixels");
  s.add("optics.vignetting", &o.vignetting, Bounds{0, 1, false, true},
        "relative fall-off at the corners");
  auto& n = scene.sensor;
  s.add("sensor.read_noise_grey", &n.read_noise_grey, Bounds{0, 100},
        "read noise sigma in grey levels");
  s.add("sensor.electrons_per_grey", &n.electrons_per_grey, Bounds{0, 1e6},
        "shot noise gain; 0 = off");
  s.add("sensor.seed", &n.seed, "noise seed");
  auto& p = scene.pattern;
  s.add("pattern.feature_width_um", &p.feature_width_um, Bounds{0, 1e5, true},
        "feature size along x, µm");
  s.add("pattern.feature_height_um", &p.feature_height_um, Bounds{0, 1e5, true},
        "feature size along y, µm");
  s.add("pattern.pitch_x_um", &p.pitch_x_um, Bounds{0, 1e5, true}, "feature pitch along x, µm");
  s.add("pattern.pitch_y_um", &p.pitch_y_um, Bounds{0, 1e5, true}, "feature pitch along y, µm");
  s.add("pattern.offset_x_um", &p.offset_x_um, Bounds{-1e7, 1e7},
        "feature (0,0) centre at stage 0, µm");
  s.add("pattern.offset_y_um", &p.offset_y_um, Bounds{-1e7, 1e7},
        "feature (0,0) centre at stage 0, µm");
  s.add("pattern.background_grey", &p.background_grey, Bounds{0, 255}, "substrate grey level");
  s.add("pattern.feature_grey", &p.feature_grey, Bounds{0, 255}, "feature grey level");
  s.add("pattern.placement_jitter_um", &p.placement_jitter_um, Bounds{0, 1e3},
        "sigma of placement errors, µm");
  s.add("pattern.missing_fraction", &p.missing_fraction, Bounds{0, 1},
        "fraction of missing features");
  s.add("pattern.seed", &p.seed, "product seed (jitter, defects)");
}

Error validate(const SceneConfig& scene) {
  Error errors;
  const auto& p = scene.pattern;
  auto num = io::format_number;
  if (p.feature_width_um >= p.pitch_x_um) {
    errors.add("pattern.feature_width_um = " + num(p.feature_width_um) +
               ": must be less than pattern.pitch_x_um = " + num(p.pitch_x_um) +
               " (features would merge)");
  }
  if (p.feature_height_um >= p.pitch_y_um) {
    errors.add("pattern.feature_height_um = " + num(p.feature_height_um) +
               ": must be less than pattern.pitch_y_um = " + num(p.pitch_y_um) +
               " (features would merge)");
  }
  if (p.feature_grey == p.background_grey) {
    errors.add("pattern.feature_grey = " + num(p.feature_grey) +
               ": must differ from pattern.background_grey (no contrast)");
  }
  const auto& c = scene.camera;
  if (c.exposure_s * c.fps > 1.0) {
    errors.add("camera.exposure_s = " + num(c.exposure_s) +
               ": must not exceed the frame period 1/fps = " + num(1.0 / c.fps) + " s");
  }
  if (static_cast<double>(c.width_px) * c.height_px > 64.0 * 1024 * 1024) {
    errors.add("camera.width_px x camera.height_px = " + std::to_string(c.width_px) + " x " +
               std::to_string(c.height_px) + ": must not exceed 64 Mpx");
  }
  // Barrel distortion (k1 < 0) must reach every pixel: r·(1 + k1·r²/R²) rises only up to
  // r = R/sqrt(-3·k1), where it reaches 2/3 of that; the farthest corner must lie within it.
  const calib::CameraParams params = camera_params(c);
  double r_max = 0.0;
  for (Vec2 corner : {Vec2{-0.5, -0.5}, Vec2{c.width_px - 0.5, -0.5}, Vec2{-0.5, c.height_px - 0.5},
                      Vec2{c.width_px - 0.5, c.height_px - 0.5}}) {
    r_max = std::max(r_max, norm(corner - params.principal_point_px));
  }
  if (c.k1 < 0.0 &&
      2.0 / 3.0 * params.distortion_radius_px / std::sqrt(-3.0 * c.k1) < 1.1 * r_max) {
    errors.add("camera.k1 = " + num(c.k1) +
               ": barrel distortion this strong folds over before the image corner " +
               "(2R/(3 sqrt(-3 k1)) must exceed 1.1 times the corner's distance from the principal "
               "point)");
  }
  auto model = calib::TelecentricCamera::create(params);
  if (!model) errors.merge(model.error());
  return errors;
}

calib::CameraParams camera_params(const CameraConfig& c) {
  calib::CameraParams p;
  p.um_per_px_x = c.um_per_px_x;
  p.um_per_px_y = c.um_per_px_y;
  p.rotation_deg = c.rotation_deg;
  p.skew_deg = c.skew_deg;
  p.k1 = c.k1;
  p.principal_point_px = {c.principal_point_x.value_or(0.5 * (c.width_px - 1)),
                          c.principal_point_y.value_or(0.5 * (c.height_px - 1))};
  p.distortion_radius_px = calib::TelecentricCamera::diagonal_radius_px(c.width_px, c.height_px);
  return p;
}

}  // namespace kiloservo::sim
