// SPDX-License-Identifier: MIT
#include "kiloservo/detect/pixel_locking.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

#include "kiloservo/detect/feature_detector.hpp"
#include "kiloservo/sim/camera_simulator.hpp"

namespace kiloservo::detect {
namespace {

// S, the window's response to shading across an edge, against the pass's sums integrated
// numerically: a step of contrast 1 at the window's centre, blurred by a Gaussian of σ' (σ and the
// pixel's box), under a factor 1 + g·u. The window sum less h·(both level regions' means) falls
// short of the unshaded one's by g·S to first order in g.
TEST(PixelLocking, TheShadingResponseIsTheWindowsFirstMomentShortfall) {
  const double h = 2.0;
  for (const double sigma : {0.0, 0.5, 0.8, 1.5, 2.5}) {
    const double blur = sigma > 0.0 ? std::sqrt(sigma * sigma + 1.0 / 12.0) : 0.0;
    const auto grey = [&](double u, double g) {
      const double step = blur > 0.0 ? 0.5 * std::erfc(-u / (blur * std::sqrt(2.0))) : u > 0.0;
      return (1.0 + g * u) * (0.25 + step);  // substrate 0.25, feature 1.25
    };
    const auto integral = [&](double a, double b, double g) {  // midpoint rule, fine steps
      constexpr int kSteps = 20000;
      double sum = 0.0;
      for (int k = 0; k < kSteps; ++k) sum += grey(a + (b - a) * (k + 0.5) / kSteps, g);
      return sum * (b - a) / kSteps;
    };
    const auto shortfall = [&](double g) {
      const double low = integral(-h - 2.0, -h, g) / 2.0, high = integral(h, h + 2.0, g) / 2.0;
      return integral(-h, h, g) - h * (low + high);
    };
    const double g = 1e-3;
    const double measured = (shortfall(0.0) - shortfall(g)) / g;
    EXPECT_NEAR(PixelLocking::model_shading(sigma, h), measured, 2e-3) << "sigma " << sigma;
  }
  EXPECT_NEAR(PixelLocking::model_shading(0.0, 2.0), 4.0, 1e-12);  // h²/2 + h
  // The table, between its nodes (to 0.05 %), and where the model does not apply (a sharp edge's).
  const PixelLocking locking(2.0);
  EXPECT_NEAR(locking.gains(0.8).shading, PixelLocking::model_shading(0.8, 2.0), 2e-3);
  EXPECT_NEAR(locking.gains(1.5).shading, PixelLocking::model_shading(1.5, 2.0), 2e-3);
  EXPECT_EQ(PixelLocking(2.3).gains(0.8).shading, PixelLocking::model_shading(0.0, 2.3));
}

TEST(PixelLocking, TheModelErrsWithTheWindowPhaseAsKTimesTheShape) {
  const PixelLocking locking(2.0);
  ASSERT_TRUE(locking.applies());
  // None at phases 0 and ½ (weights ½ and 1).
  EXPECT_NEAR(PixelLocking::model_error(0.8, 2.0, 0.5), 0.0, 1e-12);
  EXPECT_NEAR(PixelLocking::model_error(0.8, 2.0, 1.0), 0.0, 1e-12);
  // About 0.005 px at most at a blur of 0.8 px. The shape holds to a tenth of the peak, or to
  // 0.0002 px where the locking is that small (σ 0.5 px: its peak is 0.0006 px).
  EXPECT_NEAR(locking.gain(0.8) * PixelLocking::shape(0.2), -0.005, 0.001);
  for (const double sigma : {0.5, 0.8, 1.2, 1.5, 2.0}) {
    const double k = locking.gain(sigma);
    const double peak = std::abs(k * PixelLocking::shape(0.25));
    for (double w = 0.05; w < 1.0; w += 0.05) {
      EXPECT_NEAR(PixelLocking::model_error(sigma, 2.0, w), k * PixelLocking::shape(w),
                  std::max(0.1 * peak, 2e-4))
          << "sigma " << sigma << ", w " << w;
    }
  }
}

TEST(PixelLocking, TheBlurComesBackFromTheRatioOfItsProfile) {
  const PixelLocking locking(2.0);
  EXPECT_EQ(locking.reach_px(), 3);
  for (const double sigma : {0.6, 0.8, 1.0, 1.5, 2.0}) {
    for (const double phase : {-0.4, 0.0, 0.25}) {
      const double ratio = PixelLocking::model_ratio(sigma, locking.reach_px(), phase);
      EXPECT_NEAR(locking.blur_from_ratio(ratio), sigma, 0.1 * sigma)
          << "sigma " << sigma << ", phase " << phase;
    }
  }
  // Out of the table's range: its ends, never NaN.
  EXPECT_EQ(locking.blur_from_ratio(2.0), 0.1);
  EXPECT_EQ(locking.blur_from_ratio(0.0), 4.0);
  EXPECT_TRUE(std::isfinite(locking.gain(100.0)));
  EXPECT_TRUE(std::isfinite(locking.gain(0.0)));
}

TEST(PixelLocking, AWindowOfAFractionalPixelCountIsNotModelled) {
  EXPECT_FALSE(PixelLocking(1.25).applies());
  EXPECT_TRUE(PixelLocking(1.5).applies());
  // Outside the detector's bounds (a workspace built before validate()): none, no tables.
  for (const double h : {0.0, -2.0, 1e9, std::nan("")}) {
    const PixelLocking none(h);
    EXPECT_FALSE(none.applies());
    EXPECT_EQ(none.gain(0.8), 0.0);
    EXPECT_TRUE(std::isnan(none.blur_from_ratio(0.3)));
  }
}

// The largest systematic error of the detected centres in y against the sub-pixel phase: the
// scene stepped over one pixel in y; at each step the mean error of the features of a row (same
// phase) over 16 noise realisations, which dithers the 8-bit quantisation.
double worst_row_error(const sim::SceneConfig& scene) {
  auto simulator = sim::CameraSimulator::create(scene);
  EXPECT_TRUE(simulator) << simulator.error().what();
  if (!simulator) return 1.0;
  Image image(simulator->width(), simulator->height());
  const DetectorConfig config;
  DetectorWorkspace workspace(config, image.width(), image.height());
  double worst = 0.0;
  for (int k = 0; k < 10; ++k) {
    simulator->render_optical({0.0, scene.camera.um_per_px_y * k / 10.0}, {});
    const std::vector<sim::FeatureTruth> truth(simulator->truth().begin(),
                                               simulator->truth().end());
    std::map<long, std::pair<double, int>> rows;  // by the row's y in 1/100 px
    for (int r = 0; r < 16; ++r) {
      EXPECT_EQ(simulator->digitise(static_cast<std::uint64_t>(100 + r), image.view()),
                sim::RenderStatus::ok);
      EXPECT_EQ(detect(image.view(), config, workspace), DetectStatus::ok);
      for (const auto& t : truth) {
        // Well inside the image: no edge near its border.
        if (t.centre_px.x < 45 || t.centre_px.x > image.width() - 45) continue;
        if (t.centre_px.y < 16 || t.centre_px.y > image.height() - 16) continue;
        for (const Feature& f : workspace.features()) {
          if (norm(f.centre_px - t.centre_px) > 1.0) continue;
          auto& row = rows[std::lround(100.0 * t.centre_px.y)];
          row.first += f.centre_px.y - t.centre_px.y;
          row.second += 1;
        }
      }
    }
    EXPECT_FALSE(rows.empty());
    for (const auto& [y, sum] : rows) {
      EXPECT_GE(sum.second, 16 * 4) << "row " << static_cast<double>(y) / 100.0;
      worst = std::max(worst, std::abs(sum.first / sum.second));
    }
  }
  return worst;
}

// Without the correction the default scene's reaches 0.0055 px, and 0.0068 px at a blur of 1.5 px
// (which the detector measures from the edges); with it, 0.0011 and 0.0019 px.
TEST(PixelLocking, TheDetectorTakesItOffTheCentres) {
  sim::SceneConfig scene;
  EXPECT_LT(worst_row_error(scene), 0.0025);
  scene.optics.blur_sigma_px = 1.5;
  EXPECT_LT(worst_row_error(scene), 0.0025);
}

}  // namespace
}  // namespace kiloservo::detect
