// SPDX-License-Identifier: MIT
// The closed loop on rendered frames: replay with a seed, and a fault → a controlled stop.
#include "kiloservo/control/closed_loop.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace kiloservo::control {
namespace {

ClosedLoopConfig short_run(LoopMode mode, double duration_s) {
  ClosedLoopConfig c;
  c.mode = mode;
  c.duration_s = duration_s;
  return c;
}

TEST(ClosedLoop, ReplaysBitIdenticallyWithTheSameSeeds) {
  ClosedLoopConfig c = short_run(LoopMode::kConstantVelocity, 0.2);
  c.stage.force_noise_n = 0.01;
  c.stage.seed = 5;
  c.scene.sensor.seed = 9;
  std::printf("seeds: stage %llu, sensor %llu\n", static_cast<unsigned long long>(c.stage.seed),
              static_cast<unsigned long long>(c.scene.sensor.seed));
  const auto a = run_closed_loop(c).value(), b = run_closed_loop(c).value();
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (std::size_t k = 0; k < a.frames.size(); ++k) {
    ASSERT_EQ(a.frames[k].true_um, b.frames[k].true_um) << k;
    ASSERT_EQ(a.frames[k].measured_um, b.frames[k].measured_um) << k;
    ASSERT_EQ(a.frames[k].force_n, b.frames[k].force_n) << k;
  }
  c.scene.sensor.seed = 10;
  const auto d = run_closed_loop(c).value();
  EXPECT_NE(d.frames.back().measured_um, a.frames.back().measured_um);
}

TEST(ClosedLoop, ConstantVelocityRunsWithoutFaultAndTracks) {
  const auto r = run_closed_loop(short_run(LoopMode::kConstantVelocity, 0.4)).value();
  EXPECT_EQ(r.faults, 0U) << r.first_fault;
  ASSERT_TRUE(r.tracking_error_um_rms);
  EXPECT_LT(*r.tracking_error_um_rms, 1.0);
  ASSERT_TRUE(r.feature_velocity_error_pct_max);
  EXPECT_LT(*r.feature_velocity_error_pct_max, 1.0);
  EXPECT_GT(r.crossings.size(), 20U);
  EXPECT_FALSE(r.settle_ms_p50);  // not this mode's figure
}

TEST(ClosedLoop, ALostRowBringsTheStageToAControlledStop) {
  // A product without features (missing_fraction = 1): the encoder never gets a reference, so
  // the loop faults on the first frame and the stage must not move.
  ClosedLoopConfig c = short_run(LoopMode::kConstantVelocity, 0.3);
  c.scene.pattern.missing_fraction = 1.0;
  const auto r = run_closed_loop(c).value();
  EXPECT_EQ(r.faults, 1U);
  EXPECT_FALSE(r.first_fault.empty());
  EXPECT_LT(norm(r.frames.back().true_um), 1.0);
  EXPECT_LT(norm(r.frames.back().velocity_um_s), 1.0);
}

TEST(ClosedLoop, ACameraFailureWhileMovingBrakesToRestWithoutRunaway) {
  // At 0.3 s, running at 20 mm/s, the frames go black: no features, the encoder coasts for three
  // frames, then the loop faults and brakes open loop at 2 m/s² (10 ms from 20 mm/s).
  ClosedLoopConfig c = short_run(LoopMode::kConstantVelocity, 0.5);
  c.blind_from_s = 0.3;
  const auto r = run_closed_loop(c).value();
  ASSERT_EQ(r.faults, 1U);
  std::printf("first fault: %s\n", r.first_fault.c_str());
  const auto k = static_cast<std::size_t>(0.3 / 1e-3);
  EXPECT_NEAR(r.frames[k].velocity_um_s.x, 20000.0, 100.0);
  EXPECT_LT(std::abs(r.frames.back().velocity_um_s.x), 50.0);  // at rest (Coulomb creep at most)
  // Stopped within the braking distance v²/2a = 100 µm plus the coasting frames (≈ 80 µm).
  EXPECT_LT(r.frames.back().true_um.x - r.frames[k].true_um.x, 300.0);
  for (const auto& f : r.frames) {
    ASSERT_TRUE(std::isfinite(f.true_um.x) && std::isfinite(f.force_n.x));
    ASSERT_LE(std::abs(f.force_n.x), c.stage.x.force_limit_n);
  }
}

TEST(ClosedLoop, StopAndGoSettlesEachStep) {
  const auto r = run_closed_loop(short_run(LoopMode::kStopAndGo, 0.4)).value();
  EXPECT_EQ(r.faults, 0U) << r.first_fault;
  ASSERT_TRUE(r.settle_ms_p50);
  EXPECT_LE(*r.settle_ms_p50, 30.0);
  EXPECT_FALSE(r.tracking_error_um_rms);
}

TEST(ClosedLoop, BadDurationIsReported) {
  auto r = run_closed_loop(short_run(LoopMode::kStopAndGo, -1.0));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().messages()[0], "simulate: duration = -1.0 s: must be in (0, 3600]");
}

}  // namespace
}  // namespace kiloservo::control
