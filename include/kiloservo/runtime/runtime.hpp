// SPDX-License-Identifier: MIT
// The real-time loop: control::ServoLoop (the per-frame encoder, reference, controllers and
// safety that the simulation uses) driven by frame arrival from a camera::FrameSource, its forces
// sent to the stage — here the simulated sim::LiveStage (a real drive would take its place).
//
// Start: frames are taken and given back until the stream is regular (warmup_frames in a row
// within 1.5 periods; each rehearses the detection, ServoLoop::rehearse), then servoing starts at
// the next frame (its exposure is t = 0). A recorded source (FrameSource::live() false) is servoed
// from its first frame, and its last one ends the run.
//
// Per frame, in the calling thread (the loop thread): wait for the next buffer → ServoLoop::step
// (or skip() for an incomplete frame and for each frame id that never arrived: the position is
// predicted across them, too many in a row is a controlled stop) → command the stage → give the
// buffer back → push the frame's record into a lock-free SPSC ring. A logging thread drains the
// ring into the report; a full ring drops records (counted), never blocks the loop.
//
// Latency per frame: buffer arrival → command, and exposure (middle) → command; a deadline miss
// is a command later than one frame period after the exposure.
//
// Time: every time of the loop's — the frames', the waits', the stage's commands — is on the
// source's clock (FrameSource::now_s()), the host's steady clock for a camera: "the host clock"
// below. A simulated source with a clock of its own makes a run independent of the host's timing
// (tests/runtime: the loop's processing then takes no time on that clock).
//
// Commands. The stage's drive latches each force at the loop's design delay after its frame's
// exposure (control.readout_delay_s + compute_delay_s + half the exposure: what the controller
// and its feed-forward are tuned for), or when the command comes if that is later (a frame
// handled late); ServoLoop::applied() gives that time to the encoder, whose prediction across
// missing frames carries each force from when it acted.
//
// Stalls and faults. The loop waits for each frame until `watchdog_periods` (2.5) frame periods
// after the last one arrived. Then:
//   - when the timed wait itself returned more than a period late, the loop thread was not
//     running (a host or hypervisor stall, counted as a loop stall), and a camera on the same
//     host was likely stalled with it: it gets one more period to send a frame before the brake;
//   - the controlled stop's brake is commanded at once (ServoLoop::hold: the model brake, open
//     loop), and again every frame period from the host clock while no frame comes; the event
//     counts as a camera stall;
//   - frames back within `hold_s` (0.1 s): the first is measured through the encoder's aliasing
//     guard, its prediction carrying the brake's commanded motion; re-acquired, the brake goes on
//     to rest on the velocity each frame measures and servoing starts again from there (a new
//     run-up), the stall counted as resumed. A prediction too uncertain for an unambiguous
//     lattice match (a stall longer than ~12 periods at constant velocity, ~8 in a stop-and-go
//     move, with the default control.model_error_n) is a fault: the stop goes on and the run
//     ends, saying so ("could not re-acquire");
//   - silence beyond `hold_s`: the camera disappeared; the stop goes on from the host clock until
//     its forces are zero, and the run ends with that reason.
// So a camera that disappears has the stage braking within three frame periods, and never
// servoing again; a short stall costs a stop and a run-up, not the run. Frames that were queued
// while the loop thread was stalled are processed in order (their commands late: deadline
// misses). The source closing, an operator interrupt (the flag, e.g. from SIGINT) or a ServoLoop
// fault: the controlled stop every frame period — from frames when they come, from the host
// clock when not — until its forces are zero, and the run ends with the reason in `stop_reason`.
// Every brake is in the log (status "hold" / the fault) and counted in the result.
//
// Real-time contract: run_runtime() sets up (allocates the ring and the report), then the loop
// allocates nothing per frame (tests/runtime/scripted_run_test.cpp checks it).
#pragma once

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "kiloservo/camera/frame_source.hpp"
#include "kiloservo/camera/virtual_camera.hpp"
#include "kiloservo/control/closed_loop.hpp"
#include "kiloservo/core/expected.hpp"
#include "kiloservo/runtime/realtime.hpp"

namespace kiloservo::runtime {

struct RuntimeConfig {
  control::ClosedLoopConfig loop;  // scene (frame rate, exposure), stage, control, mode
  RealtimeSettings realtime;
  double duration_s = 10.0;
  double watchdog_periods = 2.5;       // no frame for this long: brake (a stall, see above)
  double hold_s = 0.1;                 // silent longer: the camera disappeared (0: at once)
  double first_frame_timeout_s = 3.0;  // for a first frame
  double settle_timeout_s = 10.0;      // for warmup_frames regular frames, once frames come
  int warmup_frames = 20;              // regular frames in a row before servoing starts
  std::size_t log_capacity = 16384;    // records in the ring
};

struct LatencyFigures {
  double p50_us = 0.0, p99_us = 0.0, max_us = 0.0;
};

struct RuntimeResult {
  control::ClosedLoopResult loop;     // frames (true_um from the truth source, else NaN), figures
  std::uint64_t frames_expected = 0;  // frame ids from the first to the last frame
  std::uint64_t frames_complete = 0;
  std::uint64_t frames_incomplete = 0;
  std::uint64_t frames_missed = 0;    // ids that never arrived
  std::uint64_t periods_skipped = 0;  // no frame by its force's time: skipped then (see .cpp)
  std::uint64_t frames_too_late = 0;  // came after their period was skipped: measured only
  std::uint64_t deadline_misses = 0;
  std::uint64_t log_dropped = 0;
  std::uint64_t camera_stalls = 0;       // watchdog expiries: the brake commanded
  std::uint64_t loop_stalls = 0;         // of those or of late frames: the loop thread overslept
  std::uint64_t stalls_resumed = 0;      // re-acquired and servoing again
  std::uint64_t hold_ticks = 0;          // brake commands from the host clock (no frame)
  double stall_ms_max = 0.0;             // longest silence that frames ended
  double frame_rate_fps = 0.0;           // frame ids per second of exposure time
  std::optional<double> host_steal_pct;  // CPU time the hypervisor took meanwhile (host_steal.hpp)
  LatencyFigures arrival_to_command, exposure_to_command, processing;
  std::vector<double> arrival_to_command_us, exposure_to_command_us;  // per logged frame
  RealtimeReport realtime;
  std::string stop_reason;  // empty: the duration ran out
  bool truth_known = false;
};

// `stage`: the plant to command (may be null: the forces are only logged, and the encoder predicts
// from the measured motion alone: ClosedLoopConfig::forces_act false). `truth`: the scene's
// truth per frame (may be null: the error figures are then null). `interrupt`: set from another
// thread or a signal handler to stop safely (may be null).
Expected<RuntimeResult> run_runtime(const RuntimeConfig& config, camera::FrameSource& source,
                                    sim::LiveStage* stage, const camera::TruthSource* truth,
                                    const std::atomic<bool>* interrupt);

}  // namespace kiloservo::runtime
