// SPDX-License-Identifier: MIT
// The loop's real-time contract: nothing allocated on the loop thread from the warm-up's second
// frame to the last frame, on every path a period can take — a frame stepped, an incomplete one,
// ids that never arrived, a frame handed over late and the periods skipped on time after it, a
// silence braked from the host clock and re-acquired after it, an operator's stop braked to rest.
// A rendered camera on a script (no GigE Vision, so in CI): the host's timing may change which
// path a period takes, not what is counted.
#include <gtest/gtest.h>

#include "kiloservo/control/closed_loop.hpp"
#include "kiloservo/runtime/runtime.hpp"
#include "rendered_camera.hpp"

namespace kiloservo::runtime {
namespace {

// Each mode, through an operator's stop braked to rest on the frames after the script's events.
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

}  // namespace
}  // namespace kiloservo::runtime
