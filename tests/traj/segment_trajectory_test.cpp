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
    if (p.a) {
      ASSERT_NEAR(s.a, *p.a, 1e-6);
    }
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

TEST(SegmentTrajectory, RefusesAccelerationsForCubicsAndAnUndeterminedQuintic) {
  const std::vector<ViaPoint> points = {{0.0, 0.0, 1.0}, {1.0, 1.5}, {2.0, 2.0, 1.0, 0.5}};
  auto traj = SegmentTrajectory::cubic(points);
  ASSERT_FALSE(traj);
  ASSERT_EQ(traj.error().messages().size(), 1U);
  EXPECT_EQ(traj.error().messages()[0],
            "via point 2: acceleration 0.5 given: two-point cubics cannot meet accelerations "
            "(use the quintic segments)");
  EXPECT_FALSE(SegmentTrajectory::quintic(std::span(points).first(1)));
  const std::vector<ViaPoint> two = {{0.0, 0.0}, {1.0, 1.5}};
  auto quintic = SegmentTrajectory::quintic(two);
  ASSERT_FALSE(quintic);
  EXPECT_EQ(quintic.error().messages()[0],
            "via points: two points without a velocity or an acceleration: the least-jerk quintic "
            "is not determined (any parabola through them has no jerk): give one");
  // A cubic's least squared acceleration through two points is the straight line.
  auto line = SegmentTrajectory::cubic(two);
  ASSERT_TRUE(line) << line.error().what();
  EXPECT_NEAR(line->at(0.3).v, 1.5, 1e-12);
  EXPECT_NEAR(line->at(0.3).a, 0.0, 1e-12);
}

// Free velocities and accelerations everywhere: positions on a parabola at uneven times give
// the parabola back (it has no jerk, and the least-jerk quintic is unique from 3 points on), and
// positions on a line give the line from the cubics.
TEST(SegmentTrajectory, FreeDerivativesReproduceAParabolaAndALine) {
  Xoshiro256pp rng(21);
  for (int trial = 0; trial < 200; ++trial) {
    const double t0 = rng.uniform(-10.0, 10.0), c0 = rng.uniform(-1e3, 1e3);
    const double c1 = rng.uniform(-1e4, 1e4), c2 = rng.uniform(-1e5, 1e5);
    std::vector<ViaPoint> parabola, line;
    double t = t0;
    const std::size_t n = 3 + rng() % 40;
    for (std::size_t k = 0; k < n; ++k) {
      const double u = t - t0;
      parabola.push_back({t, c0 + c1 * u + c2 * u * u});
      line.push_back({t, c0 + c1 * u});
      t += rng.uniform(1e-3, 2e-2);
    }
    auto quintic = SegmentTrajectory::quintic(parabola);
    auto cubic = SegmentTrajectory::cubic(line);
    ASSERT_TRUE(quintic) << quintic.error().what();
    ASSERT_TRUE(cubic) << cubic.error().what();
    for (int s = 0; s <= 50; ++s) {
      const double ts = t0 + (t - t0) * s / 50.0 * 0.999;
      const double u = ts - t0;
      const State q = quintic->at(ts);
      const double scale =
          std::abs(c0) + std::abs(c1) * (t - t0) + std::abs(c2) * (t - t0) * (t - t0);
      EXPECT_NEAR(q.q, c0 + c1 * u + c2 * u * u, 1e-9 * scale) << "trial " << trial;
      EXPECT_NEAR(q.v, c1 + 2.0 * c2 * u, 1e-7 * (std::abs(c1) + std::abs(c2)))
          << "trial " << trial;
      EXPECT_NEAR(q.a, 2.0 * c2, 1e-5 * std::abs(c2) + 1e-6) << "trial " << trial;
      EXPECT_NEAR(cubic->at(ts).v, c1, 1e-7 * std::abs(c1) + 1e-9) << "trial " << trial;
    }
  }
}

// Free velocities on random points: the cubics' acceleration is continuous at them; the quintics'
// snap is continuous where the velocity is free (and its jerk where the acceleration is).
TEST(SegmentTrajectory, FreeVelocitiesMakeTheNextDerivativesContinuous) {
  Xoshiro256pp rng(22);
  for (int trial = 0; trial < 500; ++trial) {
    auto points = random_points(rng, 3 + rng() % 20, true);
    for (auto& p : points) {
      if (rng() % 2 == 0) p.v.reset();
    }
    std::vector<ViaPoint> cubic_points = points;
    for (auto& p : cubic_points) p.a.reset();
    auto cubic = SegmentTrajectory::cubic(cubic_points);
    auto quintic = SegmentTrajectory::quintic(points);
    ASSERT_TRUE(cubic) << cubic.error().what();
    ASSERT_TRUE(quintic) << quintic.error().what();
    EXPECT_LT(quintic->max_acceleration_step(), 1e-7) << "trial " << trial;
    for (std::size_t k = 1; k + 1 < points.size(); ++k) {
      const ViaPoint& p = points[k];
      const double eps = 1e-5 * std::min(p.t_s - points[k - 1].t_s, points[k + 1].t_s - p.t_s);
      // The size of the derivatives here: the chords' speed over the shorter segment's time.
      const double t_min = std::min(p.t_s - points[k - 1].t_s, points[k + 1].t_s - p.t_s);
      const double speed =
          (points[k + 1].q - points[k - 1].q) / (points[k + 1].t_s - points[k - 1].t_s);
      ASSERT_NEAR(quintic->at(p.t_s).q, p.q, 1e-9 * std::max(1.0, std::abs(p.q)));
      if (!p.v) {
        // One-sided limits, extrapolated from just inside each segment (a is linear there).
        const double al = 2.0 * cubic->at(p.t_s - eps).a - cubic->at(p.t_s - 2.0 * eps).a;
        const double ar = 2.0 * cubic->at(p.t_s + eps).a - cubic->at(p.t_s + 2.0 * eps).a;
        EXPECT_NEAR(al, ar, 1e-6 * speed / t_min) << "trial " << trial << ", point " << k;
        // Snap from the jerk on each side (a quadratic in t there): the slope at the point of the
        // parabola through three samples just inside.
        const auto snap = [&](double sign) {
          const double j1 = quintic->at(p.t_s + sign * eps).j;
          const double j2 = quintic->at(p.t_s + 2.0 * sign * eps).j;
          const double j3 = quintic->at(p.t_s + 3.0 * sign * eps).j;
          return sign * (-2.5 * j1 + 4.0 * j2 - 1.5 * j3) / eps;
        };
        EXPECT_NEAR(snap(-1.0), snap(1.0), 1e-4 * 360.0 * speed / std::pow(t_min, 3))
            << "trial " << trial << ", point " << k;
      }
    }
  }
}

}  // namespace
}  // namespace kiloservo::traj
