// SPDX-License-Identifier: MIT
// The warm-up of a live stream: servoing waits for regular frames, a camera that sends nothing is
// given first_frame_timeout_s and one that streams irregularly settle_timeout_s, and either way
// the run ends with an error that names the timeout.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <string>
#include <thread>

#include "kiloservo/runtime/runtime.hpp"
#include "scripted_source.hpp"

namespace kiloservo::runtime {
namespace {

// A live source that either sends nothing or frames that never count as regular (incomplete,
// two periods apart: each wait takes 2 ms of the 1 ms period).
class UnsettledSource final : public testing::ScriptedSource {
 public:
  explicit UnsettledSource(bool sends) : sends_(sends) {}
  camera::FrameStatus next(camera::Frame& frame, double timeout_s) noexcept override {
    std::this_thread::sleep_for(std::chrono::duration<double>(std::min(timeout_s, 2e-3)));
    if (!sends_) return camera::FrameStatus::kTimeout;
    frame = {};
    frame.frame_id = ++id_;
    frame.arrival_s = frame.exposure_s = camera::host_now_s();
    frame.status = camera::FrameStatus::kIncomplete;
    return frame.status;
  }

 private:
  bool sends_;
  std::uint64_t id_ = 0;
};

TEST(Runtime, AStreamThatNeverSettlesEndsWithTheTimeoutThatApplied) {
  RuntimeConfig rc;
  rc.realtime = {};  // the normal scheduler
  rc.first_frame_timeout_s = 0.05;
  rc.settle_timeout_s = 0.2;
  for (const bool sends : {false, true}) {
    UnsettledSource source(sends);
    auto r = run_runtime(rc, source, nullptr, nullptr, nullptr);
    ASSERT_FALSE(r);
    const std::string message = r.error().what();
    EXPECT_NE(message.find("the stream did not settle within"), std::string::npos) << message;
    EXPECT_NE(message.find(sends ? "within 0.2 s" : "within 0.05 s"), std::string::npos) << message;
  }
}

}  // namespace
}  // namespace kiloservo::runtime
