// SPDX-License-Identifier: MIT
#include "kiloservo/traj/segment_trajectory.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "kiloservo/core/random.hpp"

namespace kiloservo::traj {
namespace {

std::vector<ViaPoint> random_points(Xoshiro256pp& rng, std::size_t n, bool accelerations) {
  std::vector<ViaPoint> points;
  double t = rng.uniform(-100.0, 1000.0), q = rng.uniform(-1e3, 1e3);
  for (std::size_t k = 0; k < n; ++k) {
    ViaPoint p{t, q, rng.uniform(100.0, 300.0)};
    if (accelerations && rng() % 2 == 0) p.a = rng.uniform(-50.0, 50.0);
    points.push_back(p);
    t += rng.uniform(0.3, 2.0);
    q += rng.uniform(100.0, 300.0);
  }
  return points;
}

TEST(SegmentTrajectory, CubicsMeetPositionsAndVelocitiesOnRandomInputs) {
  const std::uint64_t seed = 11;
  std::printf("seed %llu\n", static_cast<unsigned long long>(seed));
  Xoshiro256pp rng(seed);
  for (int trial = 0; trial < 2000; ++trial) {
    const auto points = random_points(rng, 2 + rng() % 20, false);
    auto traj = SegmentTrajectory::cubic(points);
    ASSERT_TRUE(traj) << traj.error().what();
    for (const auto& p : points) {
      const State s = traj->at(p.t_s);
      ASSERT_NEAR(s.q, p.q, 1e-12 * std::max(1.0, std::abs(p.q))) << "trial " << trial;
      ASSERT_NEAR(s.v, *p.v, 1e-9) << "trial " << trial;
    }
  }
}

// A long path (a wafer row's hundreds of dies) is beyond one polynomial's 64 conditions, not
// beyond the piecewise methods.
TEST(SegmentTrajectory, TakeMorePointsThanOnePolynomialCan) {
  Xoshiro256pp rng(13);
  const auto points = random_points(rng, 500, true);
  ASSERT_GT(count_constraints(points), kMaxConstraints);
  auto cubic = SegmentTrajectory::cubic(random_points(rng, 500, false));
  ASSERT_TRUE(cubic) << cubic.error().what();
  EXPECT_EQ(cubic->segments(), 499u);
  auto quintic = SegmentTrajectory::quintic(points);
  ASSERT_TRUE(quintic) << quintic.error().what();
  for (const auto& p : points) {
    const State s = quintic->at(p.t_s);
    ASSERT_NEAR(s.q, p.q, 1e-9 * std::max(1.0, std::abs(p.q)));
    ASSERT_NEAR(s.v, *p.v, 1e-6);
    if (p.a) ASSERT_NEAR(s.a, *p.a, 1e-6);
  }
  EXPECT_LT(quintic->max_acceleration_step(), 1e-6);
}

TEST(SegmentTrajectory, QuinticsAreContinuousInAccelerationAndJerk) {
  const std::uint64_t seed = 12;
  std::printf("seed %llu\n", static_cast<unsigned long long>(seed));
  Xoshiro256pp rng(seed);
  for (int trial = 0; trial < 2000; ++trial) {
    const auto points = random_points(rng, 2 + rng() % 20, true);
    auto traj = SegmentTrajectory::quintic(points);
    ASSERT_TRUE(traj) << traj.error().what();
    EXPECT_LT(traj->max_acceleration_step(), 1e-8) << "trial " << trial;
    for (std::size_t k = 0; k < points.size(); ++k) {
      const auto& p = points[k];
      const State s = traj->at(p.t_s);
      ASSERT_NEAR(s.q, p.q, 1e-12 * std::max(1.0, std::abs(p.q))) << "trial " << trial;
      ASSERT_NEAR(s.v, *p.v, 1e-9) << "trial " << trial;
      if (p.a) {
        ASSERT_NEAR(s.a, *p.a, 1e-8) << "trial " << trial;
      }
      // Free interior accelerations are chosen for continuous jerk.
      if (!p.a && k > 0 && k + 1 < points.size()) {
        // One-sided limits, extrapolated linearly from just inside each segment.
        const double eps = 1e-6 * (points[k + 1].t_s - points[k - 1].t_s);
        const double jl = 2.0 * traj->at(p.t_s - eps).j - traj->at(p.t_s - 2.0 * eps).j;
        const double jr = 2.0 * traj->at(p.t_s + eps).j - traj->at(p.t_s + 2.0 * eps).j;
        // The jerk is a difference of terms of size 60·|Δq|/T³: measure against that.
        const double t_min = std::min(p.t_s - points[k - 1].t_s, points[k + 1].t_s - p.t_s);
        const double scale = 60.0 * (points[k + 1].q - points[k - 1].q) / std::pow(t_min, 3);
        ASSERT_NEAR(jl, jr, 1e-9 * scale) << "trial " << trial;
      }
    }
  }
}

TEST(SegmentTrajectory, CubicAccelerationStepsAtInteriorPoints) {
  const std::vector<ViaPoint> points = {{0.0, 0.0, 1.0}, {1.0, 1.5, 1.0}, {2.0, 2.2, 1.0}};
  auto traj = SegmentTrajectory::cubic(points);
  ASSERT_TRUE(traj);
  EXPECT_GT(traj->max_acceleration_step(), 1.0);
}

TEST(SegmentTrajectory, NeedsAVelocityAtEveryPoint) {
  const std::vector<ViaPoint> points = {{0.0, 0.0, 1.0}, {1.0, 1.5}, {2.0, 2.0, 1.0, 0.5}};
  auto traj = SegmentTrajectory::cubic(points);
  ASSERT_FALSE(traj);
  ASSERT_EQ(traj.error().messages().size(), 2U);
  EXPECT_EQ(traj.error().messages()[0],
            "via point 1: no velocity: the segment methods need a velocity at every point");
  EXPECT_EQ(traj.error().messages()[1],
            "via point 2: acceleration 0.5 given: two-point cubics cannot meet accelerations "
            "(use the quintic segments)");
  EXPECT_FALSE(SegmentTrajectory::quintic(std::span(points).first(1)));
}

}  // namespace
}  // namespace kiloservo::traj
