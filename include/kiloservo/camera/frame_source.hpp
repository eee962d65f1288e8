// SPDX-License-Identifier: MIT
// FrameSource: where the loop's frames come from — a GigE Vision / USB3 Vision camera through
// Aravis (aravis_camera.hpp), the virtual GigE Vision camera on loopback (virtual_camera.hpp,
// read through the same Aravis path), or image files (file_source.hpp).
//
// Use: start(), then next() per frame; the frame's image stays valid until release(), which
// gives its buffer back to the source (re-queued). stop() ends acquisition. next() returns
// kIncomplete for a frame that arrived with missing packets (its image must not be used),
// kTimeout when nothing arrived within the timeout, kClosed when the source is gone or done.
// Frames whose ids were skipped (never arrived) are counted in `missed_before` of the next one.
//
// Time: a source's times — the frames' `exposure_s` and `arrival_s`, next()'s timeout — are
// seconds of its clock, now_s(): the host's steady clock (host_now_s()) for a camera and for
// files. `exposure_s` is the middle of the exposure on that clock when the source knows it (the
// virtual camera, files), otherwise the camera's time stamp mapped onto it (see
// aravis_camera.hpp). A simulated source may keep a clock of its own (the runtime tests' scripted
// camera keeps simulated time, so that a run of the loop is the same whatever the host's timing);
// whoever times itself by a source's frames reads and waits on the source's clock.
//
// Real-time contract: start() allocates every buffer; next(), release() are noexcept and
// allocate nothing.
#pragma once

#include <cstdint>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/image.hpp"
#include "kiloservo/core/vec2.hpp"

namespace kiloservo::camera {

enum class FrameStatus : std::uint8_t { kOk, kIncomplete, kTimeout, kClosed };
[[nodiscard]] const char* to_string(FrameStatus status) noexcept;

struct Frame {
  ConstGrayView image;              // valid until release()
  std::uint64_t frame_id = 0;       // the camera's id
  double exposure_s = 0.0;          // middle of the exposure (the source's clock, now_s())
  double arrival_s = 0.0;           // when the whole buffer was on the host (the same clock)
  std::uint64_t missed_before = 0;  // ids skipped since the previous frame
  FrameStatus status = FrameStatus::kClosed;
};

struct SourceCounters {
  std::uint64_t frames = 0;      // complete frames delivered
  std::uint64_t incomplete = 0;  // frames with missing packets
  std::uint64_t lost = 0;        // frame ids that never arrived
  std::uint64_t timeouts = 0;
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual Expected<void> start() = 0;
  virtual FrameStatus next(Frame& frame, double timeout_s) noexcept = 0;
  virtual void release() noexcept = 0;
  virtual void stop() noexcept = 0;
  [[nodiscard]] virtual SourceCounters counters() const noexcept = 0;
  [[nodiscard]] virtual double frame_period_s() const noexcept = 0;
  // A live stream (a camera): its first frames may come irregularly, and a frame not taken is
  // gone. A recorded source (files) plays every frame on time from the first.
  [[nodiscard]] virtual bool live() const noexcept { return true; }
  // The source's clock (see Time above), and a wait on it until `t_s`.
  [[nodiscard]] virtual double now_s() const noexcept;
  virtual void sleep_until_s(double t_s) noexcept;
};

// What the scene looked like at a frame's exposure: known only to a simulated source.
struct ExposureTruth {
  double exposure_s = 0.0;  // host steady clock
  Vec2 stage_um, velocity_um_s;
};

class TruthSource {
 public:
  virtual ~TruthSource() = default;
  // The truth of frame `frame_id` if still held (the last few hundred frames).
  virtual bool truth(std::uint64_t frame_id, ExposureTruth& out) const noexcept = 0;
};

// Seconds on the host's steady clock.
[[nodiscard]] double host_now_s() noexcept;

}  // namespace kiloservo::camera
