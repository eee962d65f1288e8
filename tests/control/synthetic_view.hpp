// SPDX-License-Identifier: MIT
// Exact feature positions for the controller tests: the default lattice seen through a camera
// model at a stage position (what a perfect detector would report), without rendering.
#pragma once

#include <cmath>
#include <vector>

#include "kiloservo/calib/telecentric_camera.hpp"
#include "kiloservo/detect/feature_detector.hpp"

namespace kiloservo::control::testing {

struct SyntheticView {
  calib::TelecentricCamera camera = calib::TelecentricCamera::create({}).value();
  double pitch_x_um = 240.0, pitch_y_um = 115.0;
  double offset_x_um = 120.0, offset_y_um = 57.5;
  int width_px = 619, height_px = 75;

  // The complete features at stage position `stage_um`.
  std::vector<detect::Feature> features(Vec2 stage_um) const {
    std::vector<detect::Feature> out;
    const int i0 = static_cast<int>(std::floor((stage_um.x - 1200.0) / pitch_x_um));
    const int j0 = static_cast<int>(std::floor((stage_um.y - 300.0) / pitch_y_um));
    for (int j = j0; j < j0 + 8; ++j) {
      for (int i = i0; i < i0 + 14; ++i) {
        const Vec2 q{offset_x_um + i * pitch_x_um, offset_y_um + j * pitch_y_um};
        const Vec2 p = camera.to_image(q - stage_um);
        const double hw = 110.0 / 3.08, hh = 40.0 / 3.08;
        if (p.x - hw < -0.5 || p.x + hw > width_px - 0.5 || p.y - hh < -0.5 ||
            p.y + hh > height_px - 0.5) {
          continue;
        }
        detect::Feature f;
        f.centre_px = p;
        f.box = {static_cast<int>(p.x - hw), static_cast<int>(p.y - hh), 71, 26};
        out.push_back(f);
      }
    }
    return out;
  }
};

}  // namespace kiloservo::control::testing
