// SPDX-License-Identifier: MIT
#include "kiloservo/detect/edge_fit.hpp"

#include <gtest/gtest.h>

#include <vector>

namespace kiloservo::detect {
namespace {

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
