// SPDX-License-Identifier: MIT
// The real-time loop on a rendered camera on a script and on simulated time (rendered_camera.hpp):
// timelines that the virtual GigE Vision camera cannot be made to give, the same run on any host
// and under the sanitizers, so in CI.
#include <gtest/gtest.h>

#include <cstdio>

#include "kiloservo/control/closed_loop.hpp"
#include "kiloservo/runtime/runtime.hpp"
#include "rendered_camera.hpp"

namespace kiloservo::runtime {
namespace {

// The real-time contract: nothing allocated on the loop thread from the warm-up's second frame to
// the last frame, on every path a period can take — a frame stepped, an incomplete one, ids that
// never arrived, a frame handed over late and the periods skipped on time after it, a silence
// braked and re-acquired after it, an operator's stop braked to rest — in each mode.
TEST(Runtime, TheLoopAllocatesNothingBetweenFramesOnAnyPath) {
  for (const auto mode : {control::LoopMode::kConstantVelocity, control::LoopMode::kStopAndGo}) {
    SCOPED_TRACE(mode == control::LoopMode::kStopAndGo ? "stop-and-go" : "constant velocity");
    RuntimeConfig rc;
    rc.realtime = {};  // the normal scheduler
    rc.duration_s = 1.0;
    rc.loop.duration_s = 1.0;
    rc.loop.mode = mode;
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
  RuntimeConfig rc;
  rc.duration_s = 0.6;
  rc.loop.duration_s = 0.6;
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

}  // namespace
}  // namespace kiloservo::runtime
