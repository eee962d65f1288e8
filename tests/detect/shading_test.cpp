// SPDX-License-Identifier: MIT
#include "kiloservo/detect/shading.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "kiloservo/calib/telecentric_camera.hpp"
#include "kiloservo/detect/feature_detector.hpp"
#include "kiloservo/sim/camera_simulator.hpp"

namespace kiloservo::detect {
namespace {

struct Measured {
  ShadingField field;
  OtsuResult global;
  bool shaded = false;
};

Measured measure(const sim::SceneConfig& scene, Vec2 stage_um) {
  auto simulator = sim::CameraSimulator::create(scene);
  EXPECT_TRUE(simulator);
  Image image(simulator->width(), simulator->height());
  EXPECT_EQ(simulator->render(stage_um, {}, 3, image.view()), sim::RenderStatus::ok);
  const DetectorConfig config;
  Measured m{ShadingField(image.width(), image.height()), {}, false};
  Histogram h{};
  m.field.sample(image.view(), config.histogram_row_step, config.histogram_column_step, h);
  // The frame's histogram is the tiles' sum: compute_histogram()'s.
  Histogram reference{};
  compute_histogram(image.view(), config.histogram_row_step, config.histogram_column_step,
                    reference);
  EXPECT_EQ(h, reference);
  m.global = otsu_threshold(h);
  m.shaded = m.field.judge(m.global, enough_contrast(m.global, config), config.min_contrast_grey,
                           config.min_separation);
  return m;
}

// The renderer's shading at a pixel: 1 - v·|d|²/R² about the image centre.
double shading_at(const sim::SceneConfig& scene, double x, double y) {
  const int w = scene.camera.width_px, h = scene.camera.height_px;
  const double r = calib::TelecentricCamera::diagonal_radius_px(w, h);
  const double dx = x - 0.5 * (w - 1), dy = y - 0.5 * (h - 1);
  return 1.0 - scene.optics.vignetting * (dx * dx + dy * dy) / (r * r);
}

TEST(ShadingField, FollowsVignettingToTheFramesBorder) {
  for (const auto& [width, height] : {std::pair{619, 75}, std::pair{640, 480}}) {
    sim::SceneConfig scene;
    scene.camera.width_px = width;
    scene.camera.height_px = height;
    scene.optics.vignetting = 0.6;
    const Measured m = measure(scene, {17.0, 5.0});
    SCOPED_TRACE(std::to_string(width) + " x " + std::to_string(height));
    EXPECT_TRUE(m.shaded);
    EXPECT_GT(m.field.tiles(), 1);
    EXPECT_EQ(m.field.measured_tiles(), m.field.tiles());
    const double substrate = scene.pattern.background_grey, feature = scene.pattern.feature_grey;
    for (double fx : {0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0}) {
      for (double fy : {0.0, 0.5, 1.0}) {
        const double x = fx * (width - 1), y = fy * (height - 1);
        const double s = shading_at(scene, x, y);
        const double middle = 0.5 * (substrate + feature) * s;
        const double level = m.field.level_at(x, y);
        if ((fx == 0.0 || fx == 1.0) && fy != 0.5 && height > 100) {
          // A frame's corner, extrapolated from 4 × 3 tiles: the fall-off is quadratic, the
          // extrapolation linear; the level still lies between the two (a feature there is cut).
          EXPECT_GT(level, substrate * s) << "at " << x << ", " << y;
          EXPECT_LT(level, feature * s) << "at " << x << ", " << y;
          continue;
        }
        // Within a sixth of the local contrast: inside the middle half of the two levels.
        EXPECT_NEAR(level, middle, (feature - substrate) * s / 6.0) << "at " << x << ", " << y;
      }
    }
    // The thresholds of a row are the level, rounded down, per block of 16 columns.
    std::vector<std::uint8_t> row(static_cast<std::size_t>(width));
    m.field.row_thresholds(height / 2, 0, width, row.data());
    for (int x = 0; x < width; ++x) {
      const int block = x / ShadingField::kBlockPx;
      EXPECT_EQ(row[static_cast<std::size_t>(x)],
                row[static_cast<std::size_t>(block * ShadingField::kBlockPx)]);
    }
    // A part of the frame gets the frame's thresholds.
    std::vector<std::uint8_t> part(50);
    m.field.row_thresholds(height / 2, 23, 50, part.data());
    for (int x = 0; x < 50; ++x) {
      EXPECT_EQ(part[static_cast<std::size_t>(x)], row[static_cast<std::size_t>(23 + x)]);
    }
  }
}

TEST(ShadingField, ATileOfNoiseOrOfSubstrateOnlyHasNoLevel) {
  sim::SceneConfig blank;  // features 1 grey over the substrate, in noise of σ 2
  blank.pattern.feature_grey = blank.pattern.background_grey + 1.0;
  blank.optics.vignetting = 0.6;  // shaded: a ramp in each tile, no two classes
  const Measured m = measure(blank, {});
  EXPECT_EQ(m.field.measured_tiles(), 0);
  EXPECT_FALSE(m.shaded);
}

}  // namespace
}  // namespace kiloservo::detect
