// SPDX-License-Identifier: MIT
#include "kiloservo/detect/otsu.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "kiloservo/core/random.hpp"
#include "kiloservo/sim/camera_simulator.hpp"

namespace kiloservo::detect {
namespace {

// The textbook definition, straight from the pixels: for every t, the two classes' weights and
// means, w0·w1·(mu0 - mu1)², the first maximum.
int brute_force_otsu(const std::vector<std::uint8_t>& pixels) {
  double best = -1.0;
  int best_t = -1;
  for (int t = 0; t < 255; ++t) {
    double n0 = 0, n1 = 0, s0 = 0, s1 = 0;
    for (std::uint8_t g : pixels) {
      if (g <= t) {
        n0 += 1;
        s0 += g;
      } else {
        n1 += 1;
        s1 += g;
      }
    }
    if (n0 == 0 || n1 == 0) continue;
    const double n = n0 + n1;
    const double d = s0 / n0 - s1 / n1;
    const double v = (n0 / n) * (n1 / n) * d * d;
    if (v > best * (1.0 + 1e-12)) {
      best = v;
      best_t = t;
    }
  }
  return best_t;
}

int fast_otsu(const std::vector<std::uint8_t>& pixels) {
  Histogram h{};
  compute_histogram(ConstGrayView(pixels.data(), static_cast<int>(pixels.size()), 1), 1, 1, h);
  return otsu_threshold(h).threshold;
}

TEST(Otsu, MatchesTheBruteForceDefinitionOnRandomMixtures) {
  const std::uint64_t seed = 977;
  SCOPED_TRACE("seed " + std::to_string(seed));
  Xoshiro256pp rng(seed);
  NormalSampler normal;
  for (int trial = 0; trial < 40; ++trial) {
    std::vector<std::uint8_t> pixels(2000);
    const double m0 = rng.uniform(0, 200), m1 = rng.uniform(m0, 255), s = rng.uniform(1, 40);
    const double frac = rng.uniform(0.05, 0.95);
    for (auto& p : pixels) {
      const double g = (rng.uniform() < frac ? m0 : m1) + s * normal(rng);
      p = static_cast<std::uint8_t>(std::clamp(g + 0.5, 0.0, 255.0));
    }
    const int expected = brute_force_otsu(pixels);
    if (expected >= 0) {
      EXPECT_EQ(fast_otsu(pixels), expected) << "trial " << trial;
    }
  }
}

TEST(Otsu, MatchesTheBruteForceDefinitionOnRenderedScenes) {
  for (double noise : {0.0, 2.0, 8.0}) {
    sim::SceneConfig scene;
    scene.sensor.read_noise_grey = noise;
    auto simulator = sim::CameraSimulator::create(scene);
    ASSERT_TRUE(simulator);
    Image image(simulator->width(), simulator->height());
    ASSERT_EQ(simulator->render({17.0, 5.0}, {}, 3, image.view()), sim::RenderStatus::ok);
    const std::vector<std::uint8_t> pixels(image.pixels().begin(), image.pixels().end());
    EXPECT_EQ(fast_otsu(pixels), brute_force_otsu(pixels)) << "noise " << noise;
  }
}

TEST(Otsu, PutsTheThresholdAtTheTopOfTheLowerModeOfTwoLevels) {
  std::vector<std::uint8_t> pixels(100, 40);
  std::fill(pixels.begin() + 60, pixels.end(), std::uint8_t{200});
  const OtsuResult r = [&] {
    Histogram h{};
    compute_histogram(ConstGrayView(pixels.data(), 100, 1), 1, 1, h);
    return otsu_threshold(h);
  }();
  EXPECT_EQ(r.threshold, 40);
  EXPECT_DOUBLE_EQ(r.mean_below, 40.0);
  EXPECT_DOUBLE_EQ(r.mean_above, 200.0);
  EXPECT_EQ(r.count_below, 60u);
}

TEST(Otsu, GivesTheOnlyLevelOfAUniformImageWithNothingAbove) {
  Histogram h{};
  h[77] = 1000;
  const OtsuResult r = otsu_threshold(h);
  EXPECT_EQ(r.threshold, 77);
  EXPECT_EQ(r.count_above, 0u);
  EXPECT_DOUBLE_EQ(r.mean_above, r.mean_below);
}

TEST(Otsu, HistogramCountsEveryStepthPixelOfEveryStepthRowOfAStridedView) {
  std::vector<std::uint8_t> buffer(10 * 6, 255);
  const GrayView view(buffer.data() + 1, 8, 5, 10);  // stride 10, a sub-view
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 8; ++x) view(x, y) = static_cast<std::uint8_t>(x);
  Histogram full{}, half{}, grid{};
  compute_histogram(view, 1, 1, full);
  compute_histogram(view, 2, 1, half);
  compute_histogram(view, 2, 3, grid);
  EXPECT_EQ(full[255], 0u);  // nothing outside the view counted
  EXPECT_EQ(full[3], 5u);
  EXPECT_EQ(half[2], 3u);  // rows 0, 2, 4
  EXPECT_EQ(half[3], 3u);
  // Rows 0, 2, 4 from columns 0, 1, 2 on, every third: {0, 3, 6}, {1, 4, 7}, {2, 5}.
  EXPECT_EQ(grid[255], 0u);
  const std::array<std::uint32_t, 8> expected = {1, 1, 1, 1, 1, 1, 1, 1};
  for (std::size_t g = 0; g < 8; ++g) EXPECT_EQ(grid[g], expected[g]) << "grey " << g;
  std::uint32_t total = 0;
  for (const std::uint32_t c : grid) total += c;
  EXPECT_EQ(total, 8u);
}

// The separation of the class means in their pooled spread tells a pattern from a unimodal
// sample: Gaussian noise gives 2.65 at any σ, a uniform ramp 2√3, two pure levels infinity.
TEST(Otsu, SeparatesTwoLevelsFromNoiseAndFromARamp) {
  Xoshiro256pp rng(3);
  NormalSampler normal;
  for (double sigma : {2.0, 10.0}) {
    Histogram h{};
    for (int k = 0; k < 200000; ++k) {
      const double g = std::clamp(std::round(120.0 + sigma * normal(rng)), 0.0, 255.0);
      ++h[static_cast<std::size_t>(g)];
    }
    EXPECT_NEAR(otsu_threshold(h).separation(), 2.65, 0.1) << "noise " << sigma;
  }
  Histogram ramp{};
  for (std::size_t g = 20; g < 220; ++g) ramp[g] = 50;
  EXPECT_NEAR(otsu_threshold(ramp).separation(), 2.0 * std::sqrt(3.0), 0.02);
  Histogram two{};
  two[40] = 600;
  two[200] = 400;
  EXPECT_TRUE(std::isinf(otsu_threshold(two).separation()));
  Histogram one{};
  one[77] = 1000;
  EXPECT_EQ(otsu_threshold(one).separation(), 0.0);
  // A pattern: 40 and 200 with noise σ 2 on both, a fifth of the samples blurred between them.
  Histogram pattern{};
  for (int k = 0; k < 100000; ++k) {
    const double u = static_cast<double>(k % 10);
    const double level = u < 4 ? 40.0 : u < 8 ? 200.0 : 40.0 + 16.0 * static_cast<double>(k % 11);
    ++pattern[static_cast<std::size_t>(
        std::clamp(std::round(level + 2.0 * normal(rng)), 0.0, 255.0))];
  }
  EXPECT_GT(otsu_threshold(pattern).separation(), 4.0);
}
}  // namespace
}  // namespace kiloservo::detect
