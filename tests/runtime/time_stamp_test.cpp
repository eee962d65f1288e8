// SPDX-License-Identifier: MIT
// A frame stamped after it arrived (a camera's clock that jumped ahead): the run ends as for a
// camera gone, braked on the host clock, and says so; its time and id gap are not taken as 107
// frames lost.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <string>
#include <thread>

#include "kiloservo/core/image.hpp"
#include "kiloservo/runtime/runtime.hpp"
#include "scripted_source.hpp"

namespace kiloservo::runtime {
namespace {

// A live source of blank frames on a regular grid of arrivals (so that the warm-up settles
// whatever the host), whose first frame after the warm-up's `regular` ones is stamped `ahead_s`
// after its arrival, its id `id_jump` after the one before.
class JumpingSource final : public testing::ScriptedSource {
 public:
  JumpingSource(int width, int height, std::uint64_t regular, double ahead_s, std::uint64_t id_jump)
      : image_(width, height), regular_(regular), ahead_s_(ahead_s), id_jump_(id_jump) {}
  Expected<void> start() override {
    start_s_ = camera::host_now_s();
    return {};
  }
  camera::FrameStatus next(camera::Frame& frame, double timeout_s) noexcept override {
    std::this_thread::sleep_for(std::chrono::duration<double>(std::min(timeout_s, 1e-3)));
    ++count_;
    const bool jumped = count_ == regular_ + 1;
    frame = {};
    frame.image = image_.view();
    frame.frame_id = jumped ? count_ - 1 + id_jump_ : count_;
    frame.missed_before = jumped ? id_jump_ - 1 : 0;
    frame.arrival_s = start_s_ + static_cast<double>(count_) * 1e-3;
    frame.exposure_s = frame.arrival_s + (jumped ? ahead_s_ : -0.4e-3);
    frame.status = camera::FrameStatus::kOk;
    return frame.status;
  }

 private:
  Image image_;
  std::uint64_t regular_;
  double ahead_s_;
  std::uint64_t id_jump_;
  double start_s_ = 0.0;
  std::uint64_t count_ = 0;
};

TEST(Runtime, AFrameStampedAfterItArrivedEndsTheRunAsACameraFault) {
  RuntimeConfig rc;
  rc.realtime = {};  // the normal scheduler
  rc.duration_s = 1.0;
  rc.loop.duration_s = 1.0;
  const auto& camera = rc.loop.scene.camera;
  JumpingSource source(camera.width_px, camera.height_px,
                       static_cast<std::uint64_t>(rc.warmup_frames) + 1, 0.106, 108);
  auto r = run_runtime(rc, source, nullptr, nullptr, nullptr);
  ASSERT_TRUE(r) << r.error().what();
  std::printf("%s\n", r->stop_reason.c_str());
  EXPECT_NE(r->stop_reason.find("was stamped 106 ms after it arrived: its clock jumped"),
            std::string::npos)
      << r->stop_reason;
  EXPECT_EQ(r->stop_reason.find("frames-lost"), std::string::npos) << r->stop_reason;
  EXPECT_EQ(r->frames_missed, 0u);  // its id gap not counted
  EXPECT_GE(r->loop.faults, 1u);
}

}  // namespace
}  // namespace kiloservo::runtime
