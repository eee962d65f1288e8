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

#include "allocation_counter.hpp"
#include "kiloservo/sim/camera_simulator.hpp"
#include "kiloservo/sim/live_stage.hpp"
#include "kiloservo/sim/xy_stage.hpp"
#include "loop_fixture.hpp"

namespace kiloservo::control {
namespace {

ClosedLoopConfig short_run(LoopMode mode, double duration_s) {
  ClosedLoopConfig c;
  c.mode = mode;
  c.duration_s = duration_s;
  return c;
}

// A ServoLoop driven by hand: the plant, the camera simulator and a frame rendered from the
// plant's state.
struct LoopRig {
  explicit LoopRig(const ClosedLoopConfig& c)
      : loop(ServoLoop::create(c).value()),
        stage(sim::XyStage::create(c.stage).value()),
        render(sim::CameraSimulator::create(c.scene).value()),
        image(c.scene.camera.width_px, c.scene.camera.height_px),
        T(1.0 / c.scene.camera.fps) {}
  ConstGrayView frame(int k) {
    render.render(stage.position_um(), stage.velocity_um_s(), static_cast<std::uint64_t>(k),
                  image.view());
    return image.view();
  }
  ServoLoop loop;
  sim::XyStage stage;
  sim::CameraSimulator render;
  Image image;
  double T;
};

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
  // Every frame detected once: tracked, but for the first (a full detection) and a few more
  // at most (features entering where no track predicts them).
  EXPECT_EQ(r.tracked_frames + r.full_detections, r.frames.size());
  EXPECT_GE(r.full_detections, 1U);
  EXPECT_LT(r.full_detections, r.frames.size() / 20);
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

// A camera stall as the real-time loop meets it: no frames for some periods, the brake on the
// host clock (the watchdog's, from three periods on; each force at once), then frames again,
// whose forces act at the design delay after their exposure.
struct Stall {
  double velocity_um_s = 20000.0;
  int periods = 8;                 // without frames
  int ticks_missed_from = -1;      // brake ticks the loop thread misses (host stall), by
  int ticks_missed_to = -1;        // period of the stall, inclusive
  bool late_end_of_brake = false;  // the frame force that ends the brake goes out late, and
                                   // the two frames after it never come
  bool old_frame_first = false;    // the first frame after it is the one exposed as it began,
                                   // handled with its own time stamp, its force acting now
};

struct StallRun {
  double resumed_at = -1.0;
  double lowest_velocity_um_s = std::numeric_limits<double>::infinity();  // from the stall on
  double worst_before_um = 0.0, worst_after_run_up_um = 0.0;              // |reference − true|
  double worst_measured_um = 0.0;  // |measured − true| of the positions the encoder gave as good
  std::uint64_t faults = 0, resumed = 0;
};

StallRun run_stall(const Stall& stall) {
  ClosedLoopConfig c = short_run(LoopMode::kConstantVelocity, 1.0);
  c.velocity_um_s = stall.velocity_um_s;
  LoopRig rig(c);
  ServoLoop& loop = rig.loop;
  const double T = rig.T, delay = loop.sample_to_force_delay_s();
  // The drive, as the runtime's: each force from its time on, in the order sent, each axis's for
  // its duration.
  sim::LiveStage drive(c.stage);
  drive.reset(0.0);
  Vec2 position, velocity, acceleration;
  double last_apply = 0.0;
  const auto send = [&](double at) {
    last_apply = std::max(at, last_apply);
    drive.command(loop.output().force_n, last_apply, loop.output().force_for_s);
    loop.applied(last_apply);
  };
  StallRun out;
  const double stall_from = 0.3;
  Image old_frame(rig.image.width(), rig.image.height());
  std::optional<double> late;  // the frame whose force goes out late
  int id = 0;
  for (int k = 0; k < 700; ++k) {
    const double t = k * T;
    drive.state(t, position, velocity, acceleration);
    if (t >= stall_from) {
      out.lowest_velocity_um_s = std::min(out.lowest_velocity_um_s, velocity.x);
    }
    const int in_stall = k - static_cast<int>(std::lround(stall_from / T));
    if (in_stall == 0 && stall.old_frame_first) {
      rig.render.render(position, velocity, static_cast<std::uint64_t>(id++), old_frame.view());
    }
    if (in_stall == stall.periods && stall.old_frame_first) {
      const bool holding = loop.holding();
      loop.step(old_frame.view(), stall_from, t);
      if (holding && !loop.holding()) out.resumed_at = t;
      send(t);
      continue;  // this period's own frame comes next period
    }
    if (in_stall >= 0 && in_stall < stall.periods) {
      const bool missed = in_stall >= stall.ticks_missed_from && in_stall <= stall.ticks_missed_to;
      if (in_stall >= 3 && !missed) {
        loop.hold(t);
        send(t);
      }
      continue;
    }
    if (late && t < *late + 2.5 * T) continue;
    rig.render.render(position, velocity, static_cast<std::uint64_t>(id++), rig.image.view());
    const ConstGrayView image = rig.image.view();
    const bool holding = loop.holding();
    loop.step(image, t);
    if (holding && !loop.holding()) out.resumed_at = t;
    // The force that ends the brake (velocity below 2 mm/s): out 0.8 ms late.
    const bool end_of_brake =
        stall.late_end_of_brake && holding && !late && std::abs(velocity.x) < 2000.0;
    if (end_of_brake) late = t;
    send(t + delay + (end_of_brake ? 8e-4 : 0.0));
    const double e = std::abs(loop.output().reference_um.x - position.x);
    if (t > c.skip_s && t < stall_from) out.worst_before_um = std::max(out.worst_before_um, e);
    if (loop.output().position_ok) {
      out.worst_measured_um =
          std::max(out.worst_measured_um,
                   norm(loop.frame_encoder().encoder().output().position_um - position));
    }
    if (out.resumed_at > 0.0 && t > out.resumed_at + c.skip_s) {
      out.worst_after_run_up_um = std::max(out.worst_after_run_up_um, e);
    }
  }
  out.faults = loop.faults();
  out.resumed = loop.resumed();
  if (loop.first_fault() != nullptr) {
    std::printf("fault: %s at %.4f s\n", loop.first_fault(), loop.first_fault_t_s());
  }
  std::printf(
      "resumed at %.3f s (faults %llu); lowest velocity from the stall on %.1f um/s; worst "
      "tracking error %.4f um before it, %.4f um after the new run-up\n",
      out.resumed_at, static_cast<unsigned long long>(out.faults), out.lowest_velocity_um_s,
      out.worst_before_um, out.worst_after_run_up_um);
  return out;
}

// At 20 mm/s; the force that brings the stage to rest goes out late and no command follows it
// for three periods. The brake must end at rest, not drive the stage back (sized from the
// velocity at the frame instead of at its force's time, ending on its model's word and held
// until the next command, it did: -2.6 mm/s, and 0.66 um of error after the run-up), and the
// new run-up must start where the stage is, so that it tracks as the first one did.
TEST(ServoLoop, AStallIsBrakedToRestAndTheRunUpStartsWhereTheStageIs) {
  Stall stall;
  stall.late_end_of_brake = true;
  const StallRun r = run_stall(stall);
  ASSERT_GT(r.resumed_at, 0.0);
  EXPECT_EQ(r.faults, 0U);
  EXPECT_EQ(r.resumed, 1U);
  EXPECT_GT(r.lowest_velocity_um_s, -sim::StageConfig{}.x.stick_velocity_um_s);
  EXPECT_LT(r.worst_after_run_up_um, 2.0 * r.worst_before_um + 0.01);
}

// The frame that ends a 12-period stall is the one exposed as it began (the camera stalled after
// its exposure), handled with that time stamp while its force acts at once: the hold's brake has
// stopped the stage by then, and the brake after the hold must be sized for that, not for the
// 20 mm/s of the frame's own time (it was: it drove the stage back at 1.2 mm/s here, at ~6 mm/s
// in a live run). The next frame comes 13 ms after the last measurement, with 20 m/s² of braking
// in between: beyond the encoder's guard, which refuses it (prediction_uncertain), never a slip.
TEST(ServoLoop, AnOldFrameThatEndsAStallIsBrakedForTheStageAsItIsWhenItsForceActs) {
  Stall stall;
  stall.periods = 12;
  stall.old_frame_first = true;
  const StallRun r = run_stall(stall);
  EXPECT_GT(r.lowest_velocity_um_s, -sim::StageConfig{}.x.stick_velocity_um_s);
  EXPECT_LT(r.worst_measured_um, 1.0);
  EXPECT_LE(r.faults, 1U);
}

// At 5 mm/s the brake stops the stage in 2.5 ms; the loop thread misses the three brake ticks
// after the first. That brake's force ends where the stage stops (held to the next tick, 4 ms
// at 2 m/s², it drove the stage back at 3 mm/s).
TEST(ServoLoop, ABrakeWhoseNextCommandIsLateEndsAtRest) {
  Stall stall;
  stall.velocity_um_s = 5000.0;
  stall.periods = 10;
  stall.ticks_missed_from = 4;
  stall.ticks_missed_to = 6;
  const StallRun r = run_stall(stall);
  EXPECT_EQ(r.faults, 0U);
  EXPECT_EQ(r.resumed, 1U);
  EXPECT_GT(r.lowest_velocity_um_s, -sim::StageConfig{}.x.stick_velocity_um_s);
}

// A fault in the middle of a move, here frames-lost after periods skipped while the move
// accelerates: the controlled stop's brake is sized for the velocity the stage has when the brake
// acts, the encoder's prediction (the last measurement and the forces commanded since). (For the
// last measured one, from before the four skips, the stage still moved at 11 mm/s 30 ms on.)
TEST(ServoLoop, AFaultMidMoveBrakesFromTheVelocityWhenTheBrakeActs) {
  const ClosedLoopConfig c = short_run(LoopMode::kStopAndGo, 1.0);
  LoopRig rig(c);
  ServoLoop& loop = rig.loop;
  const double T = rig.T, delay = loop.sample_to_force_delay_s();
  sim::LiveStage drive(c.stage);
  drive.reset(0.0);
  double last_apply = 0.0;
  Vec2 position, velocity, acceleration;
  int skip_from = -1, fault_at = -1;
  double fault_speed = 0.0, speed_after = 0.0;
  for (int k = 0; k < 600; ++k) {
    const double t = k * T;
    drive.state(t, position, velocity, acceleration);
    if (skip_from < 0 && norm(velocity) > 5000.0) skip_from = k;  // accelerating into a move
    if (skip_from >= 0 && k - skip_from <= c.max_skipped_frames) {
      loop.skip(t);
      if (loop.stopping() && fault_at < 0) {
        fault_at = k;
        fault_speed = norm(velocity);
      }
    } else {
      rig.render.render(position, velocity, static_cast<std::uint64_t>(k), rig.image.view());
      loop.step(rig.image.view(), t);
    }
    last_apply = std::max(t + delay, last_apply);
    drive.command(loop.output().force_n, last_apply, loop.output().force_for_s);
    loop.applied(last_apply);
    // Stopped at the brake's 2 m/s² within 12.5 ms from 25 mm/s: 30 ms on, at rest.
    if (fault_at >= 0 && k == fault_at + 30) speed_after = norm(velocity);
  }
  ASSERT_GE(fault_at, 0);
  EXPECT_STREQ(loop.first_fault(), "frames-lost");
  std::printf("speed at the fault %.0f um/s, 30 ms later %.1f um/s\n", fault_speed, speed_after);
  EXPECT_LT(speed_after, sim::StageConfig{}.x.stick_velocity_um_s);
}

// A hold of 60 periods without a frame, at 20 mm/s: the brake stops the stage in ~10 ms and then
// commands nothing; it must not start again (it did when it took the encoder's prediction each
// tick: more commands than the prediction keeps, and the motion of the first ones went missing).
TEST(ServoLoop, ALongHoldStaysAtRest) {
  Stall stall;
  stall.periods = 60;
  const StallRun r = run_stall(stall);
  EXPECT_GT(r.lowest_velocity_um_s, -sim::StageConfig{}.x.stick_velocity_um_s);
  EXPECT_LT(r.worst_measured_um, 1.0);  // re-acquired or stopped: never a slip
}

// Frames that come after their period was skipped (the real-time loop skips a period on time
// when its frame is late): measure() gives the encoder their positions, so that a run of them is
// not a run of frames lost; skipped without them, the same run is that fault.
TEST(ServoLoop, LateFramesMeasuredAfterTheirSkipAreNotFramesLost) {
  // Each late frame's time as its time stamp gives it: the period's own, or a few µs after it (a
  // camera clock's jitter, the rounding of exposure − first exposure against a sum of periods).
  struct Case {
    bool measured;
    double stamp_s;
  };
  for (const Case cs : {Case{true, 0.0}, Case{true, 1e-12}, Case{true, 5e-6}, Case{false, 0.0}}) {
    SCOPED_TRACE(cs.stamp_s);
    const bool measured = cs.measured;
    const ClosedLoopConfig c = short_run(LoopMode::kConstantVelocity, 1.0);
    LoopRig rig(c);
    ServoLoop& loop = rig.loop;
    const sim::XyStage& stage = rig.stage;
    testing::DelayedLoop plant(rig.stage, rig.T, loop.sample_to_force_delay_s());
    const int late_from = 200, late_to = late_from + 2 * c.max_skipped_frames;
    double worst = 0.0;
    for (int k = 0; k < 300; ++k) {
      const double t = k * rig.T;
      const ConstGrayView image = rig.frame(k);
      if (k >= late_from && k < late_to) {
        loop.skip(t);
        if (measured) loop.measure(image, t + cs.stamp_s);
      } else {
        loop.step(image, t);
      }
      if (k > late_from) {
        worst = std::max(
            worst, norm(loop.frame_encoder().encoder().output().position_um - stage.position_um()));
      }
      plant.advance(loop.output().force_n);
    }
    if (measured) {
      EXPECT_EQ(loop.faults(), 0U) << loop.first_fault();
      EXPECT_LT(worst, 0.05);  // the encoder measured them: its error stays the noise's
    } else {
      EXPECT_EQ(loop.faults(), 1U);
      EXPECT_STREQ(loop.first_fault(), "frames-lost");
    }
  }
}

// skip_would_fault() says when one more skip is the frames-lost fault (the real-time loop then
// waits for the frame, or for its watchdog, instead of skipping on time); a measured frame ends
// the run of skips.
TEST(ServoLoop, SaysWhenASkipWouldBeTheFramesLostFault) {
  const ClosedLoopConfig c = short_run(LoopMode::kConstantVelocity, 1.0);
  LoopRig rig(c);
  ServoLoop& loop = rig.loop;
  testing::DelayedLoop plant(rig.stage, rig.T, loop.sample_to_force_delay_s());
  int k = 0;
  const auto period = [&](bool skipped) {
    const double t = k * rig.T;
    if (skipped) {
      loop.skip(t);
    } else {
      loop.step(rig.frame(k), t);
    }
    plant.advance(loop.output().force_n);
    ++k;
  };
  while (k < 100) period(false);
  for (int round = 0; round < 2; ++round) {
    for (int i = 0; i < c.max_skipped_frames; ++i) {
      EXPECT_FALSE(loop.skip_would_fault()) << round << ", skip " << i;
      period(true);
    }
    EXPECT_TRUE(loop.skip_would_fault()) << round;
    if (round == 0) period(false);  // a frame: the run of skips ends
  }
  EXPECT_EQ(loop.faults(), 0U) << loop.first_fault();
  period(true);  // the one skip too many
  EXPECT_EQ(loop.faults(), 1U);
  EXPECT_STREQ(loop.first_fault(), "frames-lost");
}

// A frame handled after a brake tick of the hold, though its exposure came before it (the loop
// thread held up): its command acts from when it is sent, and the tick's brake acted until then;
// the encoder's prediction must keep that brake's motion (replaced from its start, it lost it,
// and the next frame's measurement was implausible).
TEST(ServoLoop, ACommandSentAfterABrakeTickLeavesThatBrakeInThePrediction) {
  const ClosedLoopConfig c = short_run(LoopMode::kConstantVelocity, 1.0);
  LoopRig rig(c);
  ServoLoop& loop = rig.loop;
  const double T = rig.T;
  testing::DelayedLoop plant(rig.stage, T, loop.sample_to_force_delay_s());
  int k = 0;
  for (; k < 300; ++k) {
    loop.step(rig.frame(k), k * T);
    plant.advance(loop.output().force_n);
  }
  // Frame k's image (exposure k·T); the camera then stalls. The watchdog's brake at (k + 2.5)·T,
  // at once; frame k handled only at (k + 4.5)·T.
  const ConstGrayView image = rig.frame(k);
  const double tick = (k + 2.5) * T, handled = (k + 4.5) * T;
  loop.hold(tick);
  loop.applied(tick);
  const double brake = loop.output().force_n.x;
  ASSERT_LT(brake, -1.0);
  loop.step(image, k * T);
  loop.applied(handled);
  const auto& encoder = loop.frame_encoder().encoder();
  const double v_frame = encoder.output().velocity_um_s.x;
  // The tick's brake (model: force over mass, friction aside) from the tick to the handling.
  const double dv = brake / c.stage.x.mass_kg * 1e6 * (handled - tick);
  EXPECT_LT(encoder.predict_velocity_um_s(handled).x, v_frame + 0.8 * dv);
}

// The per-frame calls the real-time loop makes allocate nothing after the first frame.
// The warm-up frames' rehearsal leaves nothing behind: the loop servos after it exactly as
// without it (its first frame a full detection, the encoder unreferenced until then).
TEST(ServoLoop, ARehearsalBeforeServoingChangesNothing) {
  LoopRig rehearsed(ClosedLoopConfig{}), plain(ClosedLoopConfig{});
  for (int k = 0; k < 3; ++k) rehearsed.loop.rehearse(rehearsed.frame(100 + k));
  for (int k = 0; k < 20; ++k) {
    const double t = k * 1e-3;
    rehearsed.loop.step(rehearsed.frame(k), t);
    plain.loop.step(plain.frame(k), t);
    ASSERT_EQ(rehearsed.loop.output().measured_um, plain.loop.output().measured_um) << k;
    ASSERT_EQ(rehearsed.loop.output().force_n, plain.loop.output().force_n) << k;
  }
}

TEST(ServoLoop, StepSkipMeasureHoldAndRehearseAllocateNothing) {
  LoopRig rig(ClosedLoopConfig{});
  ServoLoop& loop = rig.loop;
  loop.step(rig.frame(0), 0.0);
  const ConstGrayView image = rig.frame(1);
  kiloservo::testing::AllocationCounter counter;
  loop.rehearse(image);
  loop.step(image, 1e-3);
  loop.skip(2e-3);
  loop.measure(image, 2e-3);  // that period's frame, come late
  loop.applied(2.9e-3);
  loop.step(image, 3e-3);
  loop.hold(4e-3);  // a camera stall's brake, then frames again
  loop.hold(5e-3);
  loop.step(image, 6e-3);
  EXPECT_EQ(counter.count(), 0u);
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
