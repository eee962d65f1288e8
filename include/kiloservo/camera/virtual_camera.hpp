// SPDX-License-Identifier: MIT
// VirtualCamera: the rendered scene served as a GigE Vision camera — Aravis' ArvGvFakeCamera on
// a network interface (127.0.0.1 by default: loopback only), its fill-pattern callback rendering
// each frame with sim::CameraSimulator at the simulated stage's state at that moment. Any GigE
// Vision client sees it (AravisCamera opens it by device_id() or by the interface's address).
//
// The stage (sim::LiveStage) is the sim::XyStage advanced on the host's steady clock: the renderer
// reads its state at the frame's time, a controller (the runtime, in the same process) commands
// its forces; each read or command first integrates the stage up to now under the force held.
//
// Timing: Aravis' camera thread starts a frame at each period's start and polls without sleeping
// until the next one. The fill callback first sleeps until render_margin_s before the next slot,
// then renders and returns: the frames stay periodic, and the thread is busy only ~60 % of the
// time — so it can run SCHED_FIFO (fifo_priority) without exhausting the kernel's real-time
// budget. The margin is what a late wake-up may cost before the frame misses its slot and the
// next one with it: 0.6 ms made 993–995 fps in three 10 s runs of `kiloservo run` on a shared
// 2-core machine where 0.4 ms made 964–985. A frame's exposure time is that moment on the slots'
// grid, as a camera's timer gives it: a thread woken late renders the stage as it was then (with
// the time of the wake-up, the host's wake-up jitter became exposure-time jitter, and the tracking
// error of `kiloservo run` grew from the simulation's ~0.008 µm RMS to ~0.03 µm).
//
// Threads: the fake camera's own thread renders (the renderer takes ~0.2 ms per frame) and sends
// the packets; the loop's command() is lock-free (a ring the readers empty), state() integrates
// under a mutex among its readers (sim/live_stage.hpp). The truth of the
// last 1024 frames (exposure time, stage position and velocity) is kept for the report,
// readable from any thread (per-slot sequence counters, no lock).
//
// The GenICam description: Aravis' own for its fake camera (built into libaravis); the frame rate
// goes up to 1000 fps. Packet loss is injected by the fake camera's "gvsp-lost-ratio" (each
// GVSP packet dropped with that probability).
//
// A kicker thread wakes the fake camera's thread with a GVCP register read when no frame was
// rendered for 1.2 periods: Aravis 0.8's thread otherwise oversleeps 100 ms now and then (an
// unsigned wrap in its poll timeout; see virtual_camera.cpp). kicks() counts them.
#pragma once

#include <array>
#include <atomic>
#include <memory>
#include <string>

#include "kiloservo/camera/frame_source.hpp"
#include "kiloservo/sim/live_stage.hpp"
#include "kiloservo/sim/scene_config.hpp"
#include "kiloservo/sim/stage_config.hpp"

namespace kiloservo::camera {

struct VirtualCameraConfig {
  sim::SceneConfig scene;
  sim::StageConfig stage;
  std::string interface_address = "127.0.0.1";
  std::string serial = "KS0001";
  double packet_loss = 0.0;  // probability that a GVSP packet is dropped, [0, 0.5]
  int fifo_priority = 0;     // >0: the camera's thread (render + send) at this SCHED_FIFO priority
  double render_margin_s = 6e-4;  // render this long before the next frame's slot (see above)
  int cpu = -1;                   // pin the camera's thread to this CPU (negative: no affinity)
};

class VirtualCamera final : public TruthSource {
 public:
  static Expected<std::unique_ptr<VirtualCamera>> create(const VirtualCameraConfig& config);
  ~VirtualCamera() override;
  VirtualCamera(const VirtualCamera&) = delete;
  VirtualCamera& operator=(const VirtualCamera&) = delete;

  // The id Aravis lists it under ("Aravis-Fake-" + serial).
  [[nodiscard]] std::string device_id() const;
  [[nodiscard]] const std::string& address() const noexcept { return config_.interface_address; }
  // The plant the frames are rendered from.
  [[nodiscard]] sim::LiveStage& stage() noexcept { return *stage_; }
  bool truth(std::uint64_t frame_id, ExposureTruth& out) const noexcept override;
  [[nodiscard]] std::uint64_t frames_rendered() const noexcept { return rendered_.load(); }
  [[nodiscard]] double render_us_max() const noexcept { return render_us_max_.load(); }
  // GVCP packets sent to wake the fake camera's thread from Aravis' 100 ms oversleep (see
  // virtual_camera.cpp, the kicker).
  [[nodiscard]] std::uint64_t kicks() const noexcept { return kicks_.load(); }
  // Set when the camera thread's priority was refused.
  [[nodiscard]] bool priority_refused() const noexcept { return priority_refused_.load(); }
  // Stops serving (the camera "disappears" for its clients).
  void shut_down() noexcept;
  // Fault injection: the camera's thread stops for `seconds` at its next frame (a stall: no
  // packet meanwhile), then goes on; the frame ids go on without a gap.
  void stall_for(double seconds) noexcept { stall_s_.store(seconds); }

  struct Impl;

 private:
  VirtualCamera() = default;
  static constexpr std::size_t kTruthSlots = 1024;
  struct Slot {
    std::atomic<std::uint64_t> seq{0};  // odd while written; frame_id·2+2 when done
    ExposureTruth truth;
  };
  friend struct Impl;
  VirtualCameraConfig config_;
  std::unique_ptr<sim::LiveStage> stage_;
  std::unique_ptr<Impl> impl_;
  std::array<Slot, kTruthSlots> slots_;
  std::atomic<std::uint64_t> rendered_{0};
  std::atomic<double> render_us_max_{0.0};
  std::atomic<std::uint64_t> kicks_{0};
  std::atomic<double> stall_s_{0.0};
  std::atomic<bool> priority_refused_{false};
};

}  // namespace kiloservo::camera
