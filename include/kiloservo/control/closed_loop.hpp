// SPDX-License-Identifier: MIT
// ClosedLoop: the whole paper in simulation — frames rendered from the simulated stage's own
// motion go through detection, the visual encoder, the reference (stop-and-go or constant
// velocity) and the axis controllers, and the controllers' forces move the stage.
//
// One frame k, time stamp t_k = k·T (mid-exposure):
//   1. the camera simulator renders the stage's state at t_k (position, and its velocity over the
//      exposure: motion blur);
//   2. the frame encoder (tracking detection + visual encoder) measures the position;
//   3. the reference and the PID + feed-forward compute the forces;
//   4. the stage runs on the previous forces for the sample-to-force delay (half the exposure +
//      read-out + compute, from [control]), then on the new ones up to t_{k+1} (zero-order hold).
// The simulated computation delay is the configured one, not the host's: the run is
// deterministic for a seed (the sensor, product and stage seeds), whatever the machine.
//
// Safety: a detection fault, an encoder fault (any status but ok; too_few_features for more than
// three frames in a row), a lost target or row, a re-plan beyond its features, or a non-finite
// value anywhere ends servoing: a controlled stop — the forces brake the last measured velocity
// at stop_decel_m_s2 through the nominal model, open loop (the measurement is not trusted any
// more), then go to zero. Each such event counts in `faults`; the stage is not restarted.
//
// Set-up allocates the log for the whole duration; the per-frame calls of the loop (render,
// encoder, references, controllers, plant) allocate nothing — only the stop-and-go step records
// of the report grow. This is a library function: `kiloservo simulate` only formats its result.
//
// ServoLoop is the per-frame part (steps 2 and 3, and the safety logic), shared with the real-time
// loop (runtime/): run_closed_loop() drives it with rendered frames and the plant; the runtime
// drives it with frames from a camera. A frame that did not arrive whole (lost, incomplete) is
// skip()ped: the position is predicted by the encoder from its last measurement and the motion
// the loop commanded since (each frame's force through the plant model, set_acceleration), the
// reference and the controllers run on the prediction (stop-and-go: during a move; settling, it
// holds its force), and more than max_skipped_frames in a row is a fault; the encoder's
// prediction uncertainty (which then grows with the model's error bound, not the whole
// acceleration bound) latches too when the gap gets too long for an unambiguous lattice match.
//
// A camera that goes silent (the runtime's watchdog) is hold()ed: the controlled stop's brake at
// once, on the host clock every period, not a fault. Frames coming back are measured through the
// encoder's guard (its prediction includes the brake's commanded motion; a prediction too
// uncertain for the lattice latches a fault: a stop); the brake goes on to rest, then servoing
// starts again from there (constant velocity: a new run-up from the measured position; the
// controllers' integrators cleared).
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "kiloservo/calib/telecentric_camera.hpp"
#include "kiloservo/control/constant_velocity.hpp"
#include "kiloservo/control/control_config.hpp"
#include "kiloservo/control/pid.hpp"
#include "kiloservo/control/stop_and_go.hpp"
#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/image.hpp"
#include "kiloservo/core/vec2.hpp"
#include "kiloservo/encoder/frame_encoder.hpp"
#include "kiloservo/sim/scene_config.hpp"
#include "kiloservo/sim/stage_config.hpp"

namespace kiloservo::control {

enum class LoopMode : std::uint8_t { kStopAndGo, kConstantVelocity };

struct ClosedLoopConfig {
  sim::SceneConfig scene;
  sim::StageConfig stage;
  ControlConfig control;
  detect::DetectorConfig detector;  // the encoder's detections, full and tracked
  LoopMode mode = LoopMode::kConstantVelocity;
  double velocity_um_s = 20000.0;  // constant velocity along stage x
  double duration_s = 3.0;
  double settle_band_um = 0.5;  // stop-and-go settling figure: within ±this of the target
  double skip_s = 0.1;          // constant velocity: figures after this (the run-up)
  double blind_from_s = -1.0;   // fault injection: frames from this time on are black (if >= 0)
  int max_skipped_frames = 3;   // lost/incomplete frames in a row before a controlled stop
  // Whether a drive applies the forces. Without one (a camera watched, frames replayed) they are
  // computed and logged only, and the encoder predicts from the measured motion alone, not from
  // commanded motion that never happens.
  bool forces_act = true;
};

// One line of log.csv.
struct FrameRecord {
  double t_s = 0.0;
  Vec2 true_um, measured_um, reference_um;
  Vec2 velocity_um_s;       // true
  Vec2 acceleration_um_s2;  // true
  Vec2 force_n;             // commanded this frame
  double detect_us = 0.0;   // host time of detection + encoder
  double loop_us = 0.0;     // host time of the whole frame's computation (detect → force)
  const char* status = "ok";
};

struct FeatureCrossing {
  double t_s = 0.0;
  double velocity_um_s = 0.0;  // true stage velocity along x when the camera centre crossed it
};

struct StepRecord {
  double start_s = 0.0;
  double settle_ms = 0.0;        // last time outside the band, from the start (NaN: never inside)
  std::vector<double> t_ms;      // since the start
  std::vector<double> error_um;  // |true − target|
};

struct ClosedLoopResult {
  std::vector<FrameRecord> frames;
  std::vector<FeatureCrossing> crossings;
  std::vector<StepRecord> steps;
  std::uint64_t frames_lost = 0;  // frames without an ok position
  // The encoder's detections: in windows around the tracks, or over the whole frame (tracking's
  // fallback: the first frame, a failed check, a feature entering where no track predicts it).
  std::uint64_t tracked_frames = 0, full_detections = 0;
  std::uint64_t faults = 0;
  std::string first_fault;  // empty: none
  // Figures (null where they do not apply to the mode).
  std::optional<double> encoder_error_um_rms, tracking_error_um_rms, tracking_error_um_max,
      feature_velocity_error_pct_max, settle_ms_p50;
  double detect_us_p50 = 0, detect_us_p99 = 0, loop_latency_us_p50 = 0, loop_latency_us_p99 = 0,
         loop_latency_us_max = 0;
  double wall_s = 0.0;  // host time of the run
};

enum class ServoStatus : std::uint8_t {
  kServoing,  // the position measured (or coasting on the prediction), the controllers ran
  kStopping,  // a fault or stop(): the controlled stop's forces
};

// What one frame gave.
struct ServoOutput {
  Vec2 measured_um;   // the encoder's position (predicted on a skipped frame)
  Vec2 reference_um;  // the reference at the frame's time (the measurement when not servoing)
  Vec2 force_n;       // the command for the motors
  // Per axis, how long the force acts (then none): a brake's time to stop the stage, which the
  // drive ends it at; infinite: until the next command. (The simulated loop's commands come
  // every period, and a brake lasts a period at least: there it changes nothing.)
  Vec2 force_for_s{std::numeric_limits<double>::infinity(),
                   std::numeric_limits<double>::infinity()};
  double detect_us = 0.0;
  const char* status = "ok";  // "ok", "skipped", the fault, or "stopped"
  bool position_ok = false;   // the encoder measured the position this frame
  bool new_step = false;      // stop-and-go: a new step began this frame
  bool servoed = false;       // the reference and the controllers ran this frame
};

class ServoLoop {
 public:
  // The brake's open-loop model (the controlled stop, the hold): the velocity when its last
  // command began to act, that command's acceleration through the plant model, and how long it
  // acts (to rest).
  struct Brake {
    Vec2 velocity_um_s;
    Vec2 acceleration_um_s2;
    Vec2 for_s;
  };

  static Expected<ServoLoop> create(const ClosedLoopConfig& config);

  // The stage starts at rest at the encoder's origin.
  void reset() noexcept;
  // A frame before servoing, the stage at rest: its detection only, to warm the caches
  // (FrameEncoder::rehearse); nothing of the loop's state changes.
  void rehearse(ConstGrayView image) noexcept { encoder_->rehearse(image); }
  // A whole frame, `t_s` its mid-exposure time; `acts_s`, when its force will act if that is
  // later than the design delay after it (a frame handled late: after a stall, a frame exposed
  // before it). A brake after a hold is sized for the stage as it will be then.
  ServoStatus step(ConstGrayView image, double t_s,
                   double acts_s = -std::numeric_limits<double>::infinity()) noexcept;
  // A frame that did not arrive whole: no measurement, the position predicted.
  ServoStatus skip(double t_s) noexcept;
  // Whether a skip() now would be one more than max_skipped_frames in a row: the frames-lost fault.
  [[nodiscard]] bool skip_would_fault() const noexcept {
    return skipped_in_row_ >= config_.max_skipped_frames;
  }
  // A whole frame for a period already skip()ped (it came after its force's time): the encoder
  // takes its measurement, the controllers do not run for it again. Ignored while holding or
  // stopping, and for a time more than half a period after the last step/skip/hold.
  ServoStatus measure(ConstGrayView image, double t_s) noexcept;
  // A controlled stop from now on (camera gone, operator): counts as a fault with `reason`.
  void stop(const char* reason, double t_s) noexcept;
  // No frame (the camera stalled): brake now; step() re-acquires and resumes (see above).
  ServoStatus hold(double t_s) noexcept;
  // The force of the last step/skip/hold acts from `t_s` (the loop's clock), not from the design
  // delay after its frame (a frame handled late, a brake sent at once): the encoder's prediction
  // takes that force's motion from then, the force before it acting until then.
  void applied(double t_s) noexcept;

  [[nodiscard]] const ServoOutput& output() const noexcept { return out_; }
  [[nodiscard]] bool stopping() const noexcept { return stop_active_; }
  [[nodiscard]] bool holding() const noexcept { return holding_; }
  [[nodiscard]] std::uint64_t holds() const noexcept { return holds_; }      // hold()s begun
  [[nodiscard]] std::uint64_t resumed() const noexcept { return resumed_; }  // servoing again
  [[nodiscard]] std::uint64_t faults() const noexcept { return faults_; }
  [[nodiscard]] const char* first_fault() const noexcept { return first_fault_; }  // or nullptr
  [[nodiscard]] double first_fault_t_s() const noexcept { return first_fault_t_s_; }
  [[nodiscard]] double row_y_um() const noexcept { return row_y_um_; }
  [[nodiscard]] double sample_to_force_delay_s() const noexcept { return delay_s_; }
  [[nodiscard]] const calib::TelecentricCamera& camera() const noexcept { return *camera_; }
  [[nodiscard]] const encoder::FrameEncoder& frame_encoder() const noexcept { return *encoder_; }
  [[nodiscard]] const StopAndGo& stop_and_go() const noexcept { return *sg_; }
  [[nodiscard]] const ClosedLoopConfig& config() const noexcept { return config_; }

 private:
  ServoLoop() = default;
  void servo(Vec2 meas, double t_s, bool measured, const char*& fault) noexcept;
  // `acts_s`: when this command's force acts (the frame's time + the sample-to-force delay; a
  // hold's or stop's: at once).
  void finish(const char* fault, double t_s, double acts_s) noexcept;
  void resume() noexcept;
  // The fault an encoder status is (coasting up to three frames on too few features), or null.
  const char* encoder_fault(encoder::EncoderStatus status) noexcept;
  double brake_elapsed(double acts_s) noexcept;

  ClosedLoopConfig config_;
  std::optional<calib::TelecentricCamera> camera_;
  // When the force of the frame in step() or skip() acts (t + delay or later).
  double acts_s_ = 0.0;
  std::optional<encoder::FrameEncoder> encoder_;
  std::optional<StopAndGo> sg_;
  std::optional<ConstantVelocity> cv_;
  FeedForwardModel mx_, my_;
  AxisController ax_, ay_;
  std::vector<RowFeature> row_;
  ServoOutput out_;
  double period_s_ = 1e-3, delay_s_ = 0.0;
  double row_y_um_ = 0.0, leading_x_um_ = 0.0;
  double last_t_s_ = 0.0;
  Vec2 last_meas_um_, last_velocity_um_s_;
  int coast_frames_ = 0, skipped_in_row_ = 0;
  bool started_ = false, stop_active_ = false, holding_ = false;
  Brake stop_brake_, hold_brake_;
  std::uint64_t holds_ = 0, resumed_ = 0;
  double command_from_s_ = 0.0;  // when the last force command acts from
  double command_t_s_ = -1.0;    // the step that gave it (applied() moves only that one)
  double brake_t_s_ = 0.0;       // when the brake's last command acts from (NaN: none yet)
  std::uint64_t faults_ = 0, steps_seen_ = 0;
  const char* first_fault_ = nullptr;
  double first_fault_t_s_ = 0.0;
};

// `progress(simulated_s)` is called about once per simulated second (may be empty).
Expected<ClosedLoopResult> run_closed_loop(const ClosedLoopConfig& config,
                                           const std::function<void(double)>& progress = {});

}  // namespace kiloservo::control
