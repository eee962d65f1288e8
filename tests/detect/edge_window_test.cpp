// SPDX-License-Identifier: MIT
#include "kiloservo/detect/edge_window.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "kiloservo/detect/feature_detector.hpp"

namespace kiloservo::detect {
namespace {

TEST(EdgeWindows, TheWindowReachesAboutTwiceTheBlurInWholePixelSteps) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(EdgeWindows::window_for(nan, 2.0, 8.0), 2.0);
  EXPECT_EQ(EdgeWindows::window_for(0.8, 2.0, 8.0), 2.0);  // the default scene keeps ±2 px
  EXPECT_EQ(EdgeWindows::window_for(1.2, 2.0, 8.0), 2.0);
  EXPECT_EQ(EdgeWindows::window_for(1.5, 2.0, 8.0), 3.0);
  EXPECT_EQ(EdgeWindows::window_for(2.3, 2.0, 8.0), 5.0);
  EXPECT_EQ(EdgeWindows::window_for(3.0, 2.0, 8.0), 6.0);
  EXPECT_EQ(EdgeWindows::window_for(1e300, 2.0, 8.0), 8.0);
  EXPECT_EQ(EdgeWindows::window_for(2.3, 2.0, 4.5), 4.0);  // whole steps from the smallest
  EXPECT_EQ(EdgeWindows::window_for(2.3, 2.5, 8.0), 4.5);
  EXPECT_EQ(EdgeWindows::window_for(2.3, 3.0, 3.0), 3.0);  // a fixed window
  EXPECT_EQ(EdgeWindows::window_for(-1.0, 2.0, 8.0), 2.0);
  // Bounds that validate() refuses still give the smallest, and one table.
  EXPECT_EQ(EdgeWindows::window_for(2.3, 2.0, std::numeric_limits<double>::quiet_NaN()), 2.0);
  EXPECT_EQ(EdgeWindows::window_for(2.3, 2.0, 1.0), 2.0);
  EXPECT_EQ(EdgeWindows(2.0, 1e9).size(), 7u);
  EXPECT_EQ(EdgeWindows(2.0, std::numeric_limits<double>::quiet_NaN()).size(), 1u);
}

TEST(EdgeWindows, EachWindowHasItsOwnPixelLocking) {
  const EdgeWindows windows(2.0, 8.0);
  ASSERT_EQ(windows.size(), 7u);
  EXPECT_EQ(&windows.for_blur(std::numeric_limits<double>::quiet_NaN()), &windows.smallest());
  for (const double sigma : {0.5, 1.5, 2.3, 3.0, 9.0}) {
    const PixelLocking& w = windows.for_blur(sigma);
    EXPECT_EQ(w.window_px(), EdgeWindows::window_for(sigma, 2.0, 8.0));
    EXPECT_TRUE(w.applies());
    EXPECT_EQ(w.gain(1.5), PixelLocking(w.window_px()).gain(1.5));
    // Each measures the blur with its own reach, ⌈h⌉ + 1 px (its ratio over the edge's phases).
    double ratio = 0.0;
    for (int k = 0; k < 16; ++k)
      ratio += PixelLocking::model_ratio(2.3, w.reach_px(), -0.5 + (k + 0.5) / 16) / 16;
    EXPECT_NEAR(w.blur_from_ratio(ratio), 2.3, 0.02) << "h " << w.window_px();
  }
}

// The policy of run_with_blur_window(): the smallest window measures σ; a wider one measures
// it again with its reach; another change of window keeps that σ.
TEST(EdgeWindows, AFeatureRunsWithTheWindowOfItsBlur) {
  const EdgeWindows windows(2.0, 8.0);
  double blur = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> runs;
  std::vector<double> measured = {2.3, 1.9};  // what each run with a NaN blur measures
  const auto run = [&](const PixelLocking& w) {
    runs.push_back(w.window_px());
    if (std::isnan(blur)) {
      blur = measured.front();
      measured.erase(measured.begin());
    }
    return true;
  };
  ASSERT_TRUE(run_with_blur_window(windows, blur, run));
  EXPECT_EQ(runs, (std::vector<double>{2.0, 5.0, 4.0}));
  EXPECT_EQ(blur, 1.9);
  runs.clear();  // a known blur: its window, once
  ASSERT_TRUE(run_with_blur_window(windows, blur, run));
  EXPECT_EQ(runs, (std::vector<double>{4.0}));
  blur = 0.8;  // a sharp feature keeps the smallest
  runs.clear();
  ASSERT_TRUE(run_with_blur_window(windows, blur, run));
  EXPECT_EQ(runs, (std::vector<double>{2.0}));
  const auto fails = [](const PixelLocking&) { return false; };
  EXPECT_FALSE(run_with_blur_window(windows, blur, fails));
}

TEST(EdgeWindows, TheLargestWindowMayNotBeSmallerThanTheSmallest) {
  DetectorConfig config;
  config.edge_window_px = 3.0;
  config.max_edge_window_px = 2.0;
  const Error e = validate(config);
  ASSERT_EQ(e.messages().size(), 1u);
  EXPECT_EQ(e.messages()[0],
            "detect: max_edge_window_px = 2.0: must be at least edge_window_px (3.0)");
  config.max_edge_window_px = 3.0;
  EXPECT_TRUE(validate(config).empty());
}

}  // namespace
}  // namespace kiloservo::detect
