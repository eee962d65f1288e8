// SPDX-License-Identifier: MIT
// The warm-up of a live stream: servoing waits for regular frames, a camera that sends nothing is
// given first_frame_timeout_s and one that streams irregularly settle_timeout_s, and either way
// the run ends with an error that names the timeout; a stream that ends is an error that says so,
// and an operator's interrupt ends the run without one, the stage never driven.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <string>
#include <thread>

#include "kiloservo/runtime/runtime.hpp"
#include "scripted_source.hpp"

namespace kiloservo::runtime {
namespace {

// A live source that either sends nothing or frames that never count as regular (incomplete,
// two periods apart: each wait takes 2 ms of the 1 ms period).
// After `close_after` frames it closes; at its `interrupt_at`-th it sets interrupt().
class UnsettledSource final : public testing::ScriptedSource {
 public:
  explicit UnsettledSource(bool sends, std::uint64_t close_after = 0,
                           std::uint64_t interrupt_at = 0)
      : sends_(sends), close_after_(close_after), interrupt_at_(interrupt_at) {}
  const std::atomic<bool>* interrupt() const { return &interrupt_; }
  camera::FrameStatus next(camera::Frame& frame, double timeout_s) noexcept override {
    std::this_thread::sleep_for(std::chrono::duration<double>(std::min(timeout_s, 2e-3)));
    if (!sends_) return camera::FrameStatus::kTimeout;
    if (close_after_ > 0 && id_ == close_after_) return camera::FrameStatus::kClosed;
    if (id_ + 1 == interrupt_at_) interrupt_.store(true);
    frame = {};
    frame.frame_id = ++id_;
    frame.arrival_s = frame.exposure_s = camera::host_now_s();
    frame.status = camera::FrameStatus::kIncomplete;
    return frame.status;
  }

 private:
  bool sends_;
  std::uint64_t close_after_, interrupt_at_;
  std::uint64_t id_ = 0;
  std::atomic<bool> interrupt_{false};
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

TEST(Runtime, AStreamThatEndsDuringTheWarmUpIsAnErrorThatSaysSo) {
  RuntimeConfig rc;
  UnsettledSource source(true, 5);
  auto r = run_runtime(rc, source, nullptr, nullptr, nullptr);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().what(), "camera: the stream ended during the warm-up, after 5 frames");
}

TEST(Runtime, AnInterruptDuringTheWarmUpEndsTheRunBeforeServoing) {
  RuntimeConfig rc;
  UnsettledSource source(true, 0, 5);
  auto r = run_runtime(rc, source, nullptr, nullptr, source.interrupt());
  ASSERT_TRUE(r) << r.error().what();
  EXPECT_EQ(r->stop_reason,
            "interrupted during the warm-up, before servoing: the stage did not move");
  EXPECT_TRUE(r->loop.frames.empty());
  EXPECT_EQ(r->frames_expected, 0u);
}

}  // namespace
}  // namespace kiloservo::runtime
