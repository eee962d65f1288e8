// SPDX-License-Identifier: MIT
// A camera on a script, without GigE Vision and on simulated time: frames on the frame period's
// grid, each rendered at the position of its own simulated stage (the one the loop commands) at
// its exposure and arriving 0.3 ms after it, with the timeline's events that a virtual camera
// cannot be made to give on demand (CameraScript). It is also the scene's truth.
//
// Its clock (FrameSource::now_s()) is simulated: it stands still while the loop works, and moves
// on only in next() — to the next frame's arrival, or to the end of the timeout when that comes
// first — and in sleep_until_s(). So a run is the same on any host, under a sanitizer too: the
// loop's processing takes no time, and a frame is late only when the script says so.
//
// It can count the heap allocations of the thread that takes its frames (the loop thread), from
// a given frame on: AllocationCounter (tests/support) read at each next(), so that the loop's
// work between frames is counted, its set-up and its report after the last frame are not.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <optional>
#include <vector>

#include "allocation_counter.hpp"
#include "kiloservo/camera/frame_source.hpp"
#include "kiloservo/control/closed_loop.hpp"
#include "kiloservo/core/image.hpp"
#include "kiloservo/core/random.hpp"
#include "kiloservo/sim/camera_simulator.hpp"
#include "kiloservo/sim/live_stage.hpp"
#include "scripted_source.hpp"

namespace kiloservo::runtime::testing {

// Frame ids count from 1; 0 names no frame.
struct CameraScript {
  std::uint64_t late_id = 0;  // handed over late_s after its exposure, whatever the loop's
  double late_s = 0.0;        // timeout (the loop thread held up with the camera's: a busy host)
  std::uint64_t silent_after_id = 0;  // then nothing exposed for silent_periods periods
  std::uint64_t silent_periods = 0;
  std::uint64_t incomplete_id = 0;   // arrives with packets missing
  double incomplete_fraction = 0.0;  // and so does each frame with this probability (seeded by id)
  std::uint64_t lost_after_id = 0;   // then lost_count ids exposed but never delivered
  std::uint64_t lost_count = 0;
  std::uint64_t interrupt_id =
      0;                         // sets interrupt() as it delivers this frame (an operator's stop)
  std::uint64_t hold_every = 0;  // every hold_every-th frame handed over hold_s after it arrived
  double hold_s = 0.0;           // (the loop thread held up; the camera streams on meanwhile)
};

class RenderedCamera final : public ScriptedSource, public camera::TruthSource {
 public:
  RenderedCamera(const control::ClosedLoopConfig& loop, const CameraScript& script)
      : ScriptedSource(1.0 / loop.scene.camera.fps),
        renderer_(sim::CameraSimulator::create(loop.scene).value()),
        stage_(loop.stage),
        image_(loop.scene.camera.width_px, loop.scene.camera.height_px),
        script_(script),
        truth_(kFrames) {}
  sim::LiveStage& stage() { return stage_; }
  const std::atomic<bool>* interrupt() const { return &interrupt_; }

  // Counts the taking thread's allocations from frame `id`'s next() to the last one's.
  void count_allocations_from(std::uint64_t id) { count_from_ = id; }
  [[nodiscard]] std::size_t allocations() const { return allocations_; }
  [[nodiscard]] std::uint64_t frames_counted() const {
    return counter_ ? last_id_counted_ - count_from_ : 0;
  }

  Expected<void> start() override {
    start_s_ = now_ + frame_period_s();
    return {};
  }

  camera::FrameStatus next(camera::Frame& frame, double timeout_s) noexcept override {
    if (counter_) {
      allocations_ = counter_->count();
      last_id_counted_ = id_;
    }
    if (id_ + 1 >= kFrames) return camera::FrameStatus::kClosed;
    const std::uint64_t id =
        id_ + 1 + (id_ != 0 && id_ == script_.lost_after_id ? script_.lost_count : 0);
    const double exposure = start_s_ + static_cast<double>(slot_ + id - id_ - 1) * frame_period_s();
    const bool late = id == script_.late_id;
    const double arrival = exposure + (late ? script_.late_s : 0.3e-3);
    const double until = now_ + timeout_s;
    if (arrival > until && !late) {
      now_ = until;
      return camera::FrameStatus::kTimeout;
    }
    if (id == count_from_ && !counter_) counter_.emplace();
    now_ = std::max(now_, arrival);  // the late one: the loop thread held up with the camera's
    if (script_.hold_every > 0 && id % script_.hold_every == 0) now_ = arrival + script_.hold_s;
    camera::ExposureTruth& truth = truth_[id];
    Vec2 acceleration;
    stage_.state(exposure, truth.stage_um, truth.velocity_um_s, acceleration);
    truth.exposure_s = exposure;
    renderer_.render(truth.stage_um, truth.velocity_um_s, id, image_.view());
    frame.image = image_.view();
    frame.frame_id = id;
    frame.exposure_s = exposure;
    frame.arrival_s = arrival;
    frame.missed_before = id - id_ - 1;
    const bool torn = id == script_.incomplete_id ||
                      static_cast<double>(mix64(id) >> 11) * 0x1p-53 < script_.incomplete_fraction;
    frame.status = torn ? camera::FrameStatus::kIncomplete : camera::FrameStatus::kOk;
    if (id == script_.interrupt_id) interrupt_.store(true);
    slot_ += id - id_ + (id == script_.silent_after_id ? script_.silent_periods : 0);
    id_ = id;
    return frame.status;
  }

  [[nodiscard]] double now_s() const noexcept override { return now_; }
  void sleep_until_s(double t_s) noexcept override { now_ = std::max(now_, t_s); }

  bool truth(std::uint64_t frame_id, camera::ExposureTruth& out) const noexcept override {
    if (frame_id == 0 || frame_id > id_) return false;
    out = truth_[frame_id];
    return true;
  }

 private:
  static constexpr std::uint64_t kFrames = 5000;
  sim::CameraSimulator renderer_;
  sim::LiveStage stage_;
  Image image_;
  CameraScript script_;
  std::vector<camera::ExposureTruth> truth_;
  double now_ = 100.0;  // the simulated clock
  double start_s_ = 0.0;
  std::uint64_t slot_ = 0, id_ = 0;  // the next exposure's slot on the grid; the last id given
  std::uint64_t count_from_ = 0, last_id_counted_ = 0;
  std::optional<kiloservo::testing::AllocationCounter> counter_;
  std::size_t allocations_ = 0;
  std::atomic<bool> interrupt_{false};
};

}  // namespace kiloservo::runtime::testing
