// SPDX-License-Identifier: MIT
#include "kiloservo/detect/subpixel_edge.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "kiloservo/sim/detail/edge_profile.hpp"

namespace kiloservo::detect {
namespace {

TEST(SubpixelEdge, ParabolaVertexIsExactForAParabola) {
  // y = -(x - 0.3)²: samples at -1, 0, 1.
  const auto f = [](double x) { return -(x - 0.3) * (x - 0.3); };
  EXPECT_NEAR(parabola_peak_offset(f(-1), f(0), f(1)), 0.3, 1e-12);
  EXPECT_EQ(parabola_peak_offset(1, 1, 1), 0.0);
}

// An exact pixel-integrated blurred step (the renderer's own closed form) as a double profile.
struct Profile {
  std::vector<std::uint8_t> pixels;
  PixelLine line() const { return {pixels.data(), 1, 0, static_cast<int>(pixels.size()) - 1}; }
};

std::vector<double> step(double a, double sigma, double b, double f, int n) {
  std::vector<double> v(static_cast<std::size_t>(n));
  for (int u = 0; u < n; ++u)
    v[static_cast<std::size_t>(u)] = b + (f - b) * sim::detail::step_pixel(u, a, sigma);
  return v;
}

double area_estimate(const std::vector<double>& v, double guess, double h, double b, double f,
                     bool after) {
  WindowSum sum;
  const int u0 = static_cast<int>(std::floor(guess - h + 0.5));
  const int u1 = static_cast<int>(std::ceil(guess + h - 0.5));
  for (int u = u0; u <= u1; ++u) {
    const double w = std::fmin(guess + h, u + 0.5) - std::fmax(guess - h, u - 0.5);
    if (w <= 0) continue;
    sum.inside += w * v[static_cast<std::size_t>(u)];
    sum.inside_length += w;
  }
  return area_edge_position(sum, guess - h, guess + h, b, f, after);
}

TEST(SubpixelEdge, AreaEstimateHasNoPhaseBiasOnANoiseFreeBlurredStep) {
  for (double sigma : {0.5, 0.8, 1.2}) {
    for (double phase = 0.0; phase < 1.0; phase += 0.05) {
      const double a = 10.0 + phase;
      const auto v = step(a, sigma, 40, 200, 24);
      // Window centred on the edge, 4σ each side: exact to the tails.
      EXPECT_NEAR(area_estimate(v, a, 4.0 * sigma + 0.5, 40, 200, true), a, 2e-4)
          << "sigma " << sigma << " phase " << phase;
      // Falling edge (feature before), dark polarity: same.
      const auto w = step(a, sigma, 200, 40, 24);
      std::vector<double> mirrored(w.rbegin(), w.rend());
      EXPECT_NEAR(area_estimate(mirrored, 23.0 - a, 4.0 * sigma + 0.5, 40, 200, false), 23.0 - a,
                  2e-4);
    }
  }
}

TEST(SubpixelEdge, AreaEstimateToleratesAnOffCentreNarrowWindow) {
  // A ±2 px window 0.05 px off the edge at σ 0.8 (after edge-fit's re-centring): the cut tails
  // nearly cancel; what remains is the partial end pixels' slope (≈ 0.003 px).
  for (double phase = 0.0; phase < 1.0; phase += 0.1) {
    const double a = 10.0 + phase;
    const auto v = step(a, 0.8, 40, 200, 24);
    EXPECT_NEAR(area_estimate(v, a + 0.05, 2.0, 40, 200, true), a, 4e-3);
  }
}

TEST(SubpixelEdge, ParabolaOnTheGradientIsBiasedByThePhase) {
  // The paper's estimator on the same exact profile: a bias of several hundredths of a pixel.
  double worst = 0.0;
  for (double phase = 0.0; phase < 1.0; phase += 0.05) {
    const double a = 10.0 + phase;
    const auto v = step(a, 0.8, 40, 200, 24);
    const auto g = [&](int j) {
      return 0.5 * (v[static_cast<std::size_t>(j + 1)] - v[static_cast<std::size_t>(j - 1)]);
    };
    int best = 5;
    for (int j = 5; j < 18; ++j)
      if (g(j) > g(best)) best = j;
    const double estimate = best + parabola_peak_offset(g(best - 1), g(best), g(best + 1));
    worst = std::max(worst, std::abs(estimate - a));
  }
  EXPECT_GT(worst, 0.01);
  EXPECT_LT(worst, 0.1);
}

TEST(SubpixelEdge, LevelCrossingInterpolatesBetweenTheStraddlingSamples) {
  const std::vector<std::uint8_t> p = {40, 40, 100, 180, 200};
  const PixelLine line{p.data(), 1, 0, 4};
  EXPECT_NEAR(level_crossing(line, 0, 4, 1, 120.0, true), 2.25, 1e-12);
  EXPECT_NEAR(level_crossing(line, 4, 0, -1, 120.0, false), 3.0 - 0.75, 1e-12);
  EXPECT_TRUE(std::isnan(level_crossing(line, 0, 4, 1, 250.0, true)));
}

// A search that starts on a neighbour (past the level) skips it to the first substrate sample:
// the crossing is the feature's own.
TEST(SubpixelEdge, LevelCrossingSkipsANeighbourAtTheStartOfTheSearch) {
  const std::vector<std::uint8_t> p = {200, 190, 40, 40, 100, 180, 200};
  const PixelLine line{p.data(), 1, 0, 6};
  EXPECT_NEAR(level_crossing(line, 0, 6, 1, 120.0, true), 4.25, 1e-12);
  const std::vector<std::uint8_t> q = {200, 200, 200};  // no substrate at all
  EXPECT_TRUE(std::isnan(level_crossing({q.data(), 1, 0, 2}, 0, 2, 1, 120.0, true)));
}

}  // namespace
}  // namespace kiloservo::detect
