// SPDX-License-Identifier: MIT
#include "kiloservo/detect/edge_fit.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "kiloservo/core/random.hpp"

namespace kiloservo::detect {
namespace {

// The fit as its header defines it, written the plain way: two-pass least squares over the
// inliers, the median of the inliers' residuals by sorting, the gate max(k·1.4826·MAD, tolerance)
// applied to every point, twice, stopping when nothing changes.
EdgeLine reference_fit(const std::vector<double>& s, const std::vector<double>& t,
                       std::vector<std::uint8_t>& inlier, const EdgeFitOptions& options) {
  EdgeLine line;
  line.points = static_cast<int>(s.size());
  inlier.assign(s.size(), 1);
  const auto solve = [&]() {
    double n = 0, ss = 0, st = 0;
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (inlier[i]) {
        n += 1;
        ss += s[i];
        st += t[i];
      }
    }
    if (n < 2) return false;
    const double ms = ss / n, mt = st / n;
    double sxx = 0, sxy = 0;
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (inlier[i]) {
        sxx += (s[i] - ms) * (s[i] - ms);
        sxy += (s[i] - ms) * (t[i] - mt);
      }
    }
    line.s_ref = ms;
    line.c0 = mt;
    line.c1 = sxx > 0 ? sxy / sxx : 0.0;
    line.inliers = static_cast<int>(n);
    return true;
  };
  if (!solve()) return line;
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<double> r;
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (inlier[i]) r.push_back(std::abs(t[i] - line.at(s[i])));
    }
    std::sort(r.begin(), r.end());
    const double gate =
        std::max(options.reject_sigmas * 1.4826 * r[r.size() / 2], options.min_tolerance_px);
    bool changed = false;
    for (std::size_t i = 0; i < s.size(); ++i) {
      const std::uint8_t keep = std::abs(t[i] - line.at(s[i])) <= gate ? 1 : 0;
      changed = changed || keep != inlier[i];
      inlier[i] = keep;
    }
    if (!changed) break;
    if (!solve()) return line;
  }
  double sum_sq = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (inlier[i]) sum_sq += (t[i] - line.at(s[i])) * (t[i] - line.at(s[i]));
  }
  line.rms_px = line.inliers > 2 ? std::sqrt(sum_sq / (line.inliers - 2)) : 0.0;
  return line;
}

TEST(EdgeFit, MatchesThePlainDefinitionOnRandomEdgesWithAndWithoutOutliers) {
  const std::uint64_t seed = 4242;
  SCOPED_TRACE("seed " + std::to_string(seed));
  Xoshiro256pp rng(seed);
  NormalSampler normal;
  int trials_with_rejections = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const auto n = static_cast<std::size_t>(3 + rng.uniform() * 120);
    const double origin = rng.uniform(0, 2000), slope = rng.uniform(-0.1, 0.1);
    const double offset = rng.uniform(0, 2000), noise = rng.uniform(0.001, 0.1);
    const int step = 1 + static_cast<int>(rng.uniform() * 3);
    std::vector<double> s(n), t(n);
    for (std::size_t i = 0; i < n; ++i) {
      s[i] = origin + static_cast<double>(i) * step;
      t[i] = offset + slope * (s[i] - origin) + noise * normal(rng);
      if (trial % 3 == 0 && rng.uniform() < 0.05) t[i] += rng.uniform(-2.0, 2.0);  // dust
    }
    std::vector<std::uint8_t> inlier(n), expected_inlier;
    std::vector<double> scratch(n);
    const EdgeFitOptions options;
    const EdgeLine line = fit_edge_line(s, t, inlier, scratch, options);
    const EdgeLine expected = reference_fit(s, t, expected_inlier, options);
    ASSERT_EQ(line.inliers, expected.inliers) << "trial " << trial;
    EXPECT_EQ(inlier, expected_inlier) << "trial " << trial;
    EXPECT_NEAR(line.at(origin), expected.at(origin), 1e-9) << "trial " << trial;
    EXPECT_NEAR(line.c1, expected.c1, 1e-11) << "trial " << trial;
    EXPECT_NEAR(line.rms_px, expected.rms_px, 1e-9 + 1e-6 * expected.rms_px) << "trial " << trial;
    trials_with_rejections += expected.inliers < static_cast<int>(n) ? 1 : 0;
  }
  EXPECT_GT(trials_with_rejections, 20);  // the rejection path, not only the shortcut
}

TEST(EdgeFit, FitsALineAndRejectsOutliersFromDust) {
  std::vector<double> s, t;
  for (int i = 0; i < 60; ++i) {
    s.push_back(i);
    t.push_back(5.0 + 0.03 * i + ((i % 2) ? 0.01 : -0.01));
  }
  t[10] += 1.5;  // dust
  t[40] -= 0.8;
  std::vector<std::uint8_t> inlier(s.size());
  std::vector<double> scratch(s.size());
  const EdgeLine line = fit_edge_line(s, t, inlier, scratch);
  EXPECT_EQ(line.inliers, 58);
  EXPECT_FALSE(inlier[10]);
  EXPECT_FALSE(inlier[40]);
  EXPECT_NEAR(line.c1, 0.03, 1e-3);
  EXPECT_NEAR(line.at(0.0), 5.0, 5e-3);
  EXPECT_NEAR(line.rms_px, 0.01, 2e-3);
}

TEST(EdgeFit, IntersectsAHorizontalAndAVerticalEdge) {
  EdgeLine h;  // y = 2 + 0.1 (x - 1)
  h.c0 = 2.0;
  h.c1 = 0.1;
  h.s_ref = 1.0;
  h.inliers = 10;
  EdgeLine v;  // x = 4 - 0.1 (y - 0)
  v.c0 = 4.0;
  v.c1 = -0.1;
  v.inliers = 10;
  const Vec2 p = intersect(h, v);
  EXPECT_NEAR(p.y, 2.0 + 0.1 * (p.x - 1.0), 1e-12);
  EXPECT_NEAR(p.x, 4.0 - 0.1 * p.y, 1e-12);
}

TEST(EdgeFit, NeedsTwoPoints) {
  std::vector<double> s = {1.0}, t = {2.0}, scratch(1);
  std::vector<std::uint8_t> inlier(1);
  EXPECT_FALSE(fit_edge_line(s, t, inlier, scratch).valid());
}

}  // namespace
}  // namespace kiloservo::detect
