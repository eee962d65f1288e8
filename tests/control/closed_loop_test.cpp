// SPDX-License-Identifier: MIT
// The closed loop on rendered frames: replay with a seed, and a fault → a controlled stop.
#include "kiloservo/control/closed_loop.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <utility>
#include <vector>

#include "kiloservo/sim/camera_simulator.hpp"
#include "kiloservo/sim/xy_stage.hpp"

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

// A camera stall at 20 mm/s, as the real-time loop meets it: no frames for 8 periods (the brake
// on the host clock, each force at once), then frames again, whose forces act at the design delay
// after their exposure; the one that brings the stage to rest goes out late and the frame after
// it never comes, so that brake force acts two periods. The brake must still end at rest, not
// drive the stage back (sized from the velocity at the frame instead of at the force's time, and
// ending on its model's word, it did: ~1.5 mm/s backwards), and the new run-up must start where
// the stage is, so that it tracks as the first one did.
TEST(ServoLoop, AStallIsBrakedToRestAndTheRunUpStartsWhereTheStageIs) {
  const ClosedLoopConfig c = short_run(LoopMode::kConstantVelocity, 1.0);
  auto loop = ServoLoop::create(c).value();
  auto stage = sim::XyStage::create(c.stage).value();
  auto render = sim::CameraSimulator::create(c.scene).value();
  Image image(c.scene.camera.width_px, c.scene.camera.height_px);
  const double T = 1.0 / c.scene.camera.fps, delay = loop.sample_to_force_delay_s();
  // The drive: each force from its time on, in the order sent.
  double t_stage = 0.0, last_apply = 0.0;
  Vec2 force{};
  std::vector<std::pair<double, Vec2>> pending;
  const auto advance = [&](double to) {
    std::size_t k = 0;
    for (; k < pending.size() && pending[k].first <= to; ++k) {
      stage.step(force, pending[k].first - t_stage);
      t_stage = pending[k].first;
      force = pending[k].second;
    }
    pending.erase(pending.begin(), pending.begin() + static_cast<std::ptrdiff_t>(k));
    stage.step(force, to - t_stage);
    t_stage = to;
  };
  const auto send = [&](double at) {
    last_apply = std::max(at, last_apply);
    pending.emplace_back(last_apply, loop.output().force_n);
    loop.applied(last_apply);
  };
  const double stall_from = 0.3, stall_to = stall_from + 8 * T;
  std::optional<double> late;  // the frame whose force goes out late
  double min_v_after = std::numeric_limits<double>::infinity(), resumed_at = -1.0;
  double worst_first = 0.0, worst_again = 0.0;
  std::uint64_t id = 0;
  for (double t = 0.0; t < 0.7; t += T) {
    advance(t);
    if (t >= stall_from && t < stall_to) {
      if (t >= stall_from + 3 * T) {  // the watchdog: three periods without a frame
        loop.hold(t);
        send(t);
      }
      continue;
    }
    if (late && t < *late + 1.5 * T) continue;  // the frame after the late one: never made
    render.render(stage.position_um(), stage.velocity_um_s(), id++, image.view());
    const bool holding = loop.holding();
    loop.step(image.view(), t);
    if (holding && !loop.holding()) resumed_at = t;
    // The force that ends the brake (velocity below 2 mm/s): out 0.8 ms late.
    const bool end_of_brake = holding && !late && std::abs(stage.velocity_um_s().x) < 2000.0;
    if (end_of_brake) late = t;
    send(t + delay + (end_of_brake ? 8e-4 : 0.0));
    if (t >= stall_from) min_v_after = std::min(min_v_after, stage.velocity_um_s().x);
    const double e = std::abs(loop.output().reference_um.x - stage.position_um().x);
    if (t > c.skip_s && t < stall_from) worst_first = std::max(worst_first, e);
    if (resumed_at > 0.0 && t > resumed_at + c.skip_s) worst_again = std::max(worst_again, e);
  }
  ASSERT_GT(resumed_at, 0.0);
  EXPECT_EQ(loop.faults(), 0U) << loop.first_fault();
  EXPECT_EQ(loop.resumed(), 1U);
  std::printf(
      "resumed at %.3f s; lowest velocity after the stall %.1f um/s; worst tracking "
      "error %.4f um before it, %.4f um after the new run-up\n",
      resumed_at, min_v_after, worst_first, worst_again);
  // The late force's extra period of braking leaves a creep back that friction stops at once:
  // within twice the stick velocity (the old brake: -2.6 mm/s, and 0.66 um after the run-up).
  EXPECT_GT(min_v_after, -2.0 * c.stage.x.stick_velocity_um_s);
  EXPECT_LT(worst_again, 2.0 * worst_first + 0.01);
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
