// SPDX-License-Identifier: MIT
// The real-time loop on a rendered camera on a script and on simulated time (rendered_camera.hpp):
// timelines that the virtual GigE Vision camera cannot be made to give, the same run on any host
// and under the sanitizers, so in CI.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

#include "kiloservo/control/closed_loop.hpp"
#include "kiloservo/runtime/runtime.hpp"
#include "rendered_camera.hpp"
#include "run_records.hpp"

namespace kiloservo::runtime {
namespace {

// A run of `duration_s` in `mode`, the loop's defaults otherwise (the normal scheduler: on
// simulated time nothing depends on the host's).
RuntimeConfig config(double duration_s,
                     control::LoopMode mode = control::LoopMode::kConstantVelocity) {
  RuntimeConfig rc;
  rc.duration_s = duration_s;
  rc.loop.duration_s = duration_s;
  rc.loop.mode = mode;
  return rc;
}

// The real-time contract: nothing allocated on the loop thread from the warm-up's second frame to
// the last frame, on every path a period can take — a frame stepped, an incomplete one, ids that
// never arrived, a frame handed over late and the periods skipped on time after it, a silence
// braked and re-acquired after it, an operator's stop braked to rest — in each mode.
TEST(Runtime, TheLoopAllocatesNothingBetweenFramesOnAnyPath) {
  for (const auto mode : {control::LoopMode::kConstantVelocity, control::LoopMode::kStopAndGo}) {
    SCOPED_TRACE(mode == control::LoopMode::kStopAndGo ? "stop-and-go" : "constant velocity");
    RuntimeConfig rc = config(1.0, mode);
    testing::CameraScript script;
    script.incomplete_id = 150;
    script.lost_after_id = 250;
    script.lost_count = 2;
    script.late_id = script.silent_after_id = 350;
    script.late_s = 2.5e-3;
    script.silent_periods = 6;
    script.interrupt_id = 500;
    testing::RenderedCamera camera(rc.loop, script);
    camera.count_allocations_from(2);  // the warm-up (rehearsing the detection), then servoing
    auto r = run_runtime(rc, camera, &camera.stage(), &camera, camera.interrupt());
    ASSERT_TRUE(r) << r.error().what();
    std::printf(
        "%llu frames counted, %zu allocations; %llu skipped on time, %llu brake ticks, "
        "%llu resumed; encoder %.4f um RMS\n",
        static_cast<unsigned long long>(camera.frames_counted()), camera.allocations(),
        static_cast<unsigned long long>(r->periods_skipped),
        static_cast<unsigned long long>(r->hold_ticks),
        static_cast<unsigned long long>(r->stalls_resumed),
        r->loop.encoder_error_um_rms.value_or(-1.0));
    EXPECT_EQ(camera.allocations(), 0u);
    // The script's events came, and the run went on past them to the stop.
    EXPECT_EQ(r->stop_reason, "interrupted: the stage was stopped");
    EXPECT_GE(camera.frames_counted(), 500u);
    EXPECT_EQ(r->frames_incomplete, 1u);
    EXPECT_EQ(r->frames_missed, 2u);
    EXPECT_GE(r->periods_skipped, 1u);
    EXPECT_GE(r->hold_ticks, 1u);
    EXPECT_GE(r->stalls_resumed, 1u);
  }
}

// A frame handed over 2.5 periods after its exposure, then 6 periods without one: the loop
// handles it at once, skips the next periods on time, up to the three it bridges, and brakes when
// its watchdog (3 periods from that frame's arrival) expires; the frames that come again are
// re-acquired and servoing goes on. (It skipped on instead: the fourth skip, due before the
// watchdog, was the frames-lost fault, a stop.) Never frames-lost: the camera loses no frame.
TEST(Runtime, AFrameHandedOverLateBeforeASilenceIsAStallNotFramesLost) {
  RuntimeConfig rc = config(0.6);
  rc.watchdog_periods = 3.0;
  testing::CameraScript script;
  script.late_id = script.silent_after_id = 320;
  script.late_s = 2.5e-3;
  script.silent_periods = 6;
  testing::RenderedCamera camera(rc.loop, script);
  auto r = run_runtime(rc, camera, &camera.stage(), &camera, nullptr);
  ASSERT_TRUE(r) << r.error().what();
  std::printf("%llu skipped on time, %llu stalls, %llu resumed\n",
              static_cast<unsigned long long>(r->periods_skipped),
              static_cast<unsigned long long>(r->camera_stalls),
              static_cast<unsigned long long>(r->stalls_resumed));
  EXPECT_TRUE(r->stop_reason.empty()) << r->stop_reason;
  EXPECT_EQ(r->camera_stalls, 1u);
  EXPECT_EQ(r->stalls_resumed, 1u);
  EXPECT_EQ(r->periods_skipped, static_cast<std::uint64_t>(rc.loop.max_skipped_frames));
  ASSERT_TRUE(r->loop.encoder_error_um_rms);
  EXPECT_LT(*r->loop.encoder_error_um_rms, 0.1);
}

// The stage's speed `after_s` after the run's end, on the camera's clock.
double speed_after(testing::RenderedCamera& camera, double after_s) {
  Vec2 p, v, a;
  camera.stage().state(camera.now_s() + after_s, p, v, a);
  return norm(v);
}

// The camera falls silent for good mid-move at 20 mm/s: the brake is commanded 2.5 frame periods
// after the last frame's arrival, within three of its exposure, and on every period after from the
// clock; the run ends after the 100 ms hold saying the camera disappeared; the stage is at rest.
TEST(Runtime, ACameraThatFallsSilentIsBrakedWithinThreePeriodsAndTheRunSaysSo) {
  RuntimeConfig rc = config(1.0);
  testing::CameraScript script;
  script.silent_after_id = 300;
  script.silent_periods = 1000000;
  testing::RenderedCamera camera(rc.loop, script);
  auto r = run_runtime(rc, camera, &camera.stage(), &camera, nullptr);
  ASSERT_TRUE(r) << r.error().what();
  std::printf("%s\n", r->stop_reason.c_str());
  EXPECT_NE(r->stop_reason.find("camera: no frame for"), std::string::npos) << r->stop_reason;
  EXPECT_NE(r->stop_reason.find("after frame 300: it disappeared"), std::string::npos);
  EXPECT_NE(r->stop_reason.find("braked from 2.5 frame periods"), std::string::npos);
  EXPECT_EQ(r->camera_stalls, 1u);
  EXPECT_EQ(r->stalls_resumed, 0u);
  // The periods before the watchdog's are skipped on time (predicted, servoing on), then the
  // brake, and never servoing again.
  const testing::BrakeAfterFrames b = testing::brake_after_frames(*r);
  const auto& frames = r->loop.frames;
  ASSERT_LT(b.first_brake, frames.size());
  EXPECT_STREQ(frames[b.first_brake].status, "hold");
  EXPECT_LE(frames[b.first_brake].t_s - frames[b.last_frame].t_s, 3.0 / rc.loop.scene.camera.fps);
  EXPECT_TRUE(testing::only_brakes_from(*r, b.first_brake));
  EXPECT_LT(speed_after(camera, 0.0), 10.0);  // braked from 20 mm/s
}

// A silence of 40 ms mid-move: braked, and the position cannot be re-acquired when the frames
// come back (the brake's motion is not known well enough for the lattice): a stop that says so.
TEST(Runtime, AStallTooLongToReacquireEndsInAStopThatSaysSo) {
  RuntimeConfig rc = config(1.0);
  testing::CameraScript script;
  script.silent_after_id = 300;
  script.silent_periods = 40;
  testing::RenderedCamera camera(rc.loop, script);
  auto r = run_runtime(rc, camera, &camera.stage(), &camera, nullptr);
  ASSERT_TRUE(r) << r.error().what();
  std::printf("%s\n", r->stop_reason.c_str());
  EXPECT_NE(r->stop_reason.find("camera: stalled 41.0"), std::string::npos) << r->stop_reason;
  EXPECT_NE(r->stop_reason.find("could not be re-acquired"), std::string::npos);
  EXPECT_EQ(r->camera_stalls, 1u);
  EXPECT_EQ(r->stalls_resumed, 0u);
  EXPECT_LT(speed_after(camera, 0.0), 10.0);
}

// The loop thread held up for `hold_ms` every 25 frames (a busy host; the camera streams on, its
// frames queue): the force before each hold-up acts through it, and the frames after it come in
// a burst. At constant velocity the loop rides out 6 ms ones without a fault or a slip, the
// tracking error growing (to 0.5 µm RMS); stop-and-go, whose moves take 8 m/s², 2 ms ones (before
// its creeping rule, stop_and_go.hpp, 2 ms ones timed its first step out: the overshoot crept
// back for 0.45 s). At 3 ms a move's overshoot and the corrections after it, each hit by the next
// hold-up, do not settle within the step's 0.5 s.
TEST(Runtime, TheLoopRidesOutHoldUpsOfItsThread) {
  for (const auto& [mode, hold_ms] : {std::pair{control::LoopMode::kConstantVelocity, 6.0},
                                      std::pair{control::LoopMode::kStopAndGo, 2.0}}) {
    SCOPED_TRACE(mode == control::LoopMode::kStopAndGo ? "stop-and-go" : "constant velocity");
    RuntimeConfig rc = config(1.5, mode);
    testing::CameraScript script;
    script.hold_every = 25;
    script.hold_s = hold_ms * 1e-3;
    testing::RenderedCamera camera(rc.loop, script);
    auto r = run_runtime(rc, camera, &camera.stage(), &camera, nullptr);
    ASSERT_TRUE(r) << r.error().what();
    std::printf("hold-ups of %.0f ms: %llu loop stalls; tracking %.4f um RMS, encoder %.4f um\n",
                hold_ms, static_cast<unsigned long long>(r->loop_stalls),
                r->loop.tracking_error_um_rms.value_or(-1.0),
                r->loop.encoder_error_um_rms.value_or(-1.0));
    EXPECT_TRUE(r->stop_reason.empty()) << r->stop_reason;
    EXPECT_EQ(r->loop.faults, 0u);
    ASSERT_TRUE(r->loop.encoder_error_um_rms);
    EXPECT_LT(*r->loop.encoder_error_um_rms, 0.05);  // no slip: the encoder's goal
    if (mode == control::LoopMode::kConstantVelocity) {
      ASSERT_TRUE(r->loop.tracking_error_um_rms);
      EXPECT_LT(*r->loop.tracking_error_um_rms, 1.0);
    }
  }
}

// Packet loss: 8 % of the frames incomplete (what 1 % of packets lost makes of 8-packet frames),
// at random: each skipped, the position predicted across it; no slip, and the loop runs on. At
// `run`'s limit of 5 in a row (the default 3: 4 in a row come every ~3 s at that rate).
TEST(Runtime, FramesTornByPacketLossAreSkippedWithoutASlip) {
  RuntimeConfig rc = config(3.0);
  rc.loop.max_skipped_frames = 5;
  testing::CameraScript script;
  script.incomplete_fraction = 0.08;
  testing::RenderedCamera camera(rc.loop, script);
  auto r = run_runtime(rc, camera, &camera.stage(), &camera, nullptr);
  ASSERT_TRUE(r) << r.error().what();
  std::printf("%llu of %llu frames incomplete; tracking %.4f um RMS, encoder %.4f um\n",
              static_cast<unsigned long long>(r->frames_incomplete),
              static_cast<unsigned long long>(r->frames_expected),
              r->loop.tracking_error_um_rms.value_or(-1.0),
              r->loop.encoder_error_um_rms.value_or(-1.0));
  EXPECT_TRUE(r->stop_reason.empty()) << r->stop_reason;
  EXPECT_GT(r->frames_incomplete, r->frames_expected / 20);
  ASSERT_TRUE(r->loop.encoder_error_um_rms);
  EXPECT_LT(*r->loop.encoder_error_um_rms, 0.05);
  // Every measured position on the lattice: none off by as much as a tenth of a pitch.
  double worst = 0.0;
  for (const auto& f : r->loop.frames) {
    if (std::string(f.status) == "ok" && !std::isnan(f.true_um.x)) {
      worst = std::max(worst, norm(f.measured_um - f.true_um));
    }
  }
  EXPECT_LT(worst, 0.1 * rc.loop.scene.pattern.pitch_y_um);
  ASSERT_TRUE(r->loop.tracking_error_um_rms);
  EXPECT_LT(*r->loop.tracking_error_um_rms, 0.05);
}

}  // namespace
}  // namespace kiloservo::runtime
