// SPDX-License-Identifier: MIT
#include "kiloservo/traj/replanner.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "allocation_counter.hpp"
#include "kiloservo/core/random.hpp"

namespace kiloservo::traj {
namespace {

// A row of features with the paper's 11 % spacing noise, pitch 240 µm.
std::vector<double> feature_row(Xoshiro256pp& rng, std::size_t n, double pitch, double start) {
  NormalSampler normal;
  std::vector<double> x;
  double q = start;
  for (std::size_t k = 0; k < n; ++k) {
    q += pitch * (1.0 + 0.11 * normal(rng));
    x.push_back(q);
  }
  return x;
}

// Drives a planner along a feature row as the loop would: a new feature enters the view at
// random moments; at each, the plan is switched at that instant from the current reference.
TEST(Replanner, SwitchIsContinuousInPositionVelocityAndAcceleration) {
  const std::uint64_t seed = 424242;
  std::printf("seed %llu\n", static_cast<unsigned long long>(seed));
  Xoshiro256pp rng(seed);
  int switches = 0;
  for (int trial = 0; trial < 300; ++trial) {
    ReplannerConfig config;
    config.horizon = 1 + rng() % 9;
    config.v_desired_um_s = (rng() % 2 ? 1.0 : -1.0) * rng.uniform(1e3, 4e4);
    config.zero_acceleration_at_features = rng() % 4 == 0;
    auto planner = Replanner::create(config);
    ASSERT_TRUE(planner) << planner.error().what();
    const double dir = config.v_desired_um_s > 0 ? 1.0 : -1.0;
    const double pitch = 240.0 * dir;
    const auto row = feature_row(rng, 60, pitch, 0.0);
    double t = rng.uniform(-10.0, 1000.0);
    planner->reset(t, {0.0, config.v_desired_um_s, 0.0});
    std::size_t next = 0;  // first feature still ahead
    for (int step = 0; step < 25; ++step) {
      const State now = planner->at(t);
      while (next < row.size() && (row[next] - now.q) * dir < 20.0) ++next;
      ASSERT_LT(next + config.horizon, row.size());
      const ReplanStatus status =
          planner->replan(t, now, std::span(row).subspan(next, config.horizon));
      ASSERT_EQ(status, ReplanStatus::kOk) << "trial " << trial << " step " << step;
      ++switches;
      const State after = planner->at(t);
      const double v = std::abs(config.v_desired_um_s);
      ASSERT_NEAR(after.q, now.q, 1e-9 * 240.0) << "trial " << trial << " step " << step;
      ASSERT_NEAR(after.v, now.v, 1e-9 * v) << "trial " << trial << " step " << step;
      ASSERT_NEAR(after.a, now.a, 1e-7 * v * v / 240.0) << "trial " << trial << " step " << step;
      // The plan crosses each feature at the desired velocity.
      const auto& traj = planner->trajectory();
      ASSERT_NEAR(traj.at(traj.t_end_s()).v, config.v_desired_um_s, 1e-8 * v);
      // The next feature enters after a fraction of a pitch's travel time.
      t += rng.uniform(0.05, 0.6) * 240.0 / v;
    }
  }
  EXPECT_EQ(switches, 300 * 25);
}

TEST(Replanner, RejectsBadInputAndKeepsThePreviousPlan) {
  auto planner = Replanner::create({3, 100.0, false, 1e-3});
  ASSERT_TRUE(planner);
  const double good[] = {10.0, 20.0, 30.0};
  ASSERT_EQ(planner->replan(0.0, {0.0, 100.0, 0.0}, good), ReplanStatus::kOk);
  const State before = planner->at(0.15);
  const double behind[] = {-5.0, 20.0};
  const double unordered[] = {10.0, 30.0, 20.0};
  const double nan[] = {10.0, std::nan("")};
  EXPECT_EQ(planner->replan(0.0, {0.0, 100.0, 0.0}, behind), ReplanStatus::kFeatureBehind);
  EXPECT_EQ(planner->replan(0.0, {0.0, 100.0, 0.0}, unordered), ReplanStatus::kNotMonotonic);
  EXPECT_EQ(planner->replan(0.0, {0.0, 100.0, 0.0}, nan), ReplanStatus::kNonFinite);
  EXPECT_EQ(planner->replan(0.0, {0.0, 100.0, 0.0}, {}), ReplanStatus::kNoFeatures);
  EXPECT_EQ(planner->rejected(), 4U);
  EXPECT_EQ(planner->replans(), 1U);
  EXPECT_EQ(planner->at(0.15).q, before.q);
}

TEST(Replanner, ReportsBadConfig) {
  auto planner = Replanner::create({40, 0.0, false, -1.0});
  ASSERT_FALSE(planner);
  const auto& m = planner.error().messages();
  ASSERT_EQ(m.size(), 3U);
  EXPECT_EQ(m[0],
            "replanner: horizon 40 must be in [1, 30] (capacity 64 conditions, 2 per feature)");
  EXPECT_EQ(m[1], "replanner: v_desired_um_s = 0.0: must be finite and non-zero");
  EXPECT_EQ(m[2], "replanner: min_lead_s = -1.0: must be finite and >= 0");
}

TEST(Replanner, ReplanAndEvaluateAllocateNothing) {
  auto planner = Replanner::create({7, 20000.0, false, 1e-4});
  ASSERT_TRUE(planner);
  Xoshiro256pp rng(3);
  const auto row = feature_row(rng, 40, 240.0, 0.0);
  planner->reset(0.0, {0.0, 20000.0, 0.0});
  double sink = 0.0;
  {
    kiloservo::testing::AllocationCounter counter;
    for (std::size_t k = 0; k < 20; ++k) {
      const double t = 0.012 * static_cast<double>(k);
      const State now = planner->at(t);
      std::size_t next = 0;
      while (row[next] - now.q < 20.0) ++next;
      EXPECT_EQ(planner->replan(t, now, std::span(row).subspan(next, 7)), ReplanStatus::kOk);
      for (int i = 0; i < 12; ++i) sink += planner->at(t + 0.001 * i).a;
    }
    EXPECT_EQ(counter.count(), 0U);
  }
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
}  // namespace kiloservo::traj

namespace kiloservo::traj {
namespace {

TEST(Replanner, ConstantVelocityTimingGivesTheStraightLine) {
  auto planner = Replanner::create({5, 240.0, false, 1e-4});
  ASSERT_TRUE(planner);
  const double x[] = {230.0, 500.0, 710.0, 980.0, 1190.0};
  ASSERT_EQ(planner->replan(0.0, {0.0, 240.0, 0.0}, x), ReplanStatus::kOk);
  for (double t = 0.0; t < 4.9; t += 0.1) {
    EXPECT_NEAR(planner->at(t).v, 240.0, 1e-9);
    EXPECT_NEAR(planner->at(t).a, 0.0, 1e-9);
  }
}

TEST(Replanner, FixedScheduleCrossesEachFeatureAtItsTime) {
  auto planner = Replanner::create({4, 240.0, false, 1e-4});
  ASSERT_TRUE(planner);
  const double x[] = {230.0, 500.0, 710.0, 980.0};
  const double t[] = {1.0, 2.0, 3.0, 4.0};
  ASSERT_EQ(planner->replan(0.0, {0.0, 240.0, 0.0}, x, t), ReplanStatus::kOk);
  for (int k = 0; k < 4; ++k) {
    EXPECT_NEAR(planner->at(t[k]).q, x[k], 1e-10);
    EXPECT_NEAR(planner->at(t[k]).v, 240.0, 1e-10);
  }
  const double late[] = {1.0, 2.0, 2.0, 4.0};
  EXPECT_EQ(planner->replan(0.0, {0.0, 240.0, 0.0}, x, late), ReplanStatus::kNotMonotonic);
  EXPECT_EQ(planner->replan(0.0, {0.0, 240.0, 0.0}, x, std::span(t).first(2)),
            ReplanStatus::kTimesMismatch);
}

}  // namespace
}  // namespace kiloservo::traj
