// SPDX-License-Identifier: MIT
// StopAndGo: image-based (uncalibrated) positioning from feature to feature along a row.
//
// The paper's first mode: the error is measured in the image, so lens distortion and errors of
// the camera parameters hardly matter — they only change the loop gain, not where it ends. Per
// step: take the next feature along the row (the nearest one ahead of the current target in the
// direction of travel, in the target's row), plan its image position from where it is to the
// image centre by a quintic (rest to rest, peak acceleration step_acceleration_m_s2 through the
// estimated scale), and every frame give the axis controllers the error
//   e_stage_um = J⁻¹ · (p_ref(t) − p_measured)
// where J⁻¹ (stage µm per image px) is the *estimated* inverse image Jacobian — the camera
// model's, times calibration_scale for robustness studies — and a feed-forward matched to the
// interval the force will act over: this frame's force acts from t + actuation_delay_s for one
// frame, so the feed-forward acceleration is the plan's mean acceleration over exactly that
// interval (Δv / T, the impulse the reference needs) and the velocity its mean velocity (Δq / T).
// A point sample of a quintic's acceleration instead leaves micrometres of error at the end of a
// 10 ms move, which Coulomb friction then holds. The move itself begins actuation_delay_s after
// the frame that takes the feature — when its first force acts — otherwise the plan's first
// instants would have no force behind them and the stage would end short of the centre. A scale 5 %
// off makes the feed-forward 5 % off and the loop gain 5 % off; the error still goes to zero in the
// image, so the feature still ends at the centre. The step is done when the error (through J⁻¹) has
// stayed within settle_tolerance_um for dwell_s; then the next feature is taken.
//
// A correction move. A stage at rest is held by its Coulomb friction against any force below it:
// a move that ends a few micrometres off (a scale 3 % off, a frame stalled mid-move) leaves the PID
// an error its proportional force cannot move (kp·e < F_c below ~13 µm on x at the default
// gains), and the integral creeps it off in the order of a second (the default stage's friction
// slope at rest, F_c / v_s, is a damper of 6000 N·s/m). So after the move, an error beyond the
// tolerance that has stayed put (changed by less than the tolerance) for correct_after_s — the
// stage held — or that a window of correct_after_s brought closer by less than it is still off,
// so that it would not settle within the next — the stage creeping back from an overshoot on a
// force friction nearly holds — becomes a move of its own: the same quintic from where the target
// is now to the centre, whose reference velocity gives the friction its feed-forward. A stage on
// its way back faster than that is left to the controllers. A correction ends closer, not exactly
// (at the low speeds of a short move the feed-forward covers only part of the friction: in
// simulation a 1 µm correction ends about a third short), and a few bring it within the
// tolerance: with a scale 5 % off the median step settles in 64 ms, against 129–164 ms without
// them (stop_and_go_test). (Before the creeping rule, 66 ms; and after a 2 ms hold-up of the loop
// mid-move the stage overshot by 21 µm, crept back for 0.45 s and the step timed out.) The
// step's time and its timeout count from the step.
//
// The target is followed from frame to frame as the detected feature nearest where it is expected:
// its last image position moved by the stage's measured displacement since then (the encoder's,
// through J⁻¹; without one, where it was), within 0.4 of the feature's width and height. A frame
// without it is a lost target. So frames that did not come (a stalled camera, the stage moving
// on meanwhile) do not lose it.
//
// Real-time contract: create() validates; step() is noexcept and allocates nothing.
#pragma once

#include <cstdint>
#include <limits>
#include <span>

#include "kiloservo/calib/telecentric_camera.hpp"
#include "kiloservo/control/control_config.hpp"
#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/vec2.hpp"
#include "kiloservo/detect/feature_detector.hpp"

namespace kiloservo::control {

struct StopAndGoConfig {
  Vec2 centre_px{309.0, 37.0};  // where each feature is driven to (the principal point)
  calib::Mat2 stage_um_per_px{-3.08, 0.0, 0.0, -3.08};  // estimated J⁻¹: stage µm per image px
  int direction = +1;  // travel along the image's −x (stage +x at rotation 0): +1; −1 the other way
  double step_acceleration_m_s2 = 8.0;
  double min_move_s = 0.005;
  double settle_tolerance_um = 0.5;
  double dwell_s = 0.005;
  double max_step_s = 0.5;
  // An error beyond the tolerance this long after a move: a correction move (see above).
  double correct_after_s = 0.02;
  double actuation_delay_s = 0.0;  // frame time stamp → its force acts (sample-to-force delay)
  double frame_period_s = 1e-3;    // the force is held this long
};

// From the control config, a camera model (scale, rotation, skew; the principal point) and the
// frame's exposure (for the feed-forward lead).
StopAndGoConfig stop_and_go_config(const ControlConfig& control, const calib::CameraParams& camera,
                                   double frame_period_s, double exposure_s);

enum class StopAndGoStatus : std::uint8_t {
  kMoving,      // on the planned move
  kSettling,    // the move is over, waiting for the error to settle
  kStepDone,    // settled this frame; the next target is taken next frame
  kNoTarget,    // no feature ahead to take (fault)
  kLostTarget,  // the target is not among the detected features (fault)
  kTimeout,     // not settled within max_step_s (fault)
  kNonFinite,   // a NaN input (fault)
};

[[nodiscard]] const char* to_string(StopAndGoStatus status) noexcept;
[[nodiscard]] inline bool is_fault(StopAndGoStatus s) noexcept {
  return s >= StopAndGoStatus::kNoTarget;
}

class StopAndGo {
 public:
  static Expected<StopAndGo> create(const StopAndGoConfig& config);

  void reset() noexcept;
  // One frame at time t_s (the frame's time stamp) with its detected features and the stage's
  // measured position (µm, the encoder's; NaN when unknown).
  StopAndGoStatus step(double t_s, std::span<const detect::Feature> features,
                       Vec2 position_um = {kNaN, kNaN}) noexcept;
  // A frame without a measurement (lost, incomplete): during a move (kMoving) the plan goes on
  // with the target where the predicted stage position puts it (error, velocity and acceleration
  // references as step()'s); otherwise kSettling, and the dwell does not count (kNonFinite: no
  // position to predict from).
  StopAndGoStatus predict(double t_s, Vec2 position_um) noexcept;

  // Outputs of the last step (stage units, for the axis controllers).
  [[nodiscard]] Vec2 error_um() const noexcept { return error_um_; }
  [[nodiscard]] Vec2 v_ref_um_s() const noexcept { return v_ref_um_s_; }
  [[nodiscard]] Vec2 a_ref_um_s2() const noexcept { return a_ref_um_s2_; }
  // The target's measured and reference image positions.
  [[nodiscard]] Vec2 target_px() const noexcept { return target_px_; }
  [[nodiscard]] Vec2 reference_px() const noexcept { return reference_px_; }
  // Steps begun (the first one counts), when the current one began, and the planned length of
  // its current move (the step's, or a correction's).
  [[nodiscard]] std::uint64_t steps() const noexcept { return steps_; }
  // Correction moves since reset() (see above).
  [[nodiscard]] std::uint64_t corrections() const noexcept { return corrections_; }
  [[nodiscard]] double step_start_s() const noexcept { return step_start_s_; }
  [[nodiscard]] double move_duration_s() const noexcept { return move_s_; }
  [[nodiscard]] const StopAndGoConfig& config() const noexcept { return config_; }

 private:
  explicit StopAndGo(const StopAndGoConfig& config) noexcept
      : config_(config), image_px_per_um_(config.stage_um_per_px.inverse()) {}
  bool take_next(double t_s, std::span<const detect::Feature> features) noexcept;
  // A move from start_px_ to the centre, its force acting from actuation_delay_s after t_s.
  void begin_move(double t_s) noexcept;
  // Where the target is at the stage position `position_um` (NaN without one to go from).
  [[nodiscard]] Vec2 expected_target_px(Vec2 position_um) const noexcept;
  // The reference at t_s, the error to `target_px` and the feed-forward; returns the move's phase.
  double plan(double t_s, Vec2 target_px) noexcept;
  const detect::Feature* find_target(std::span<const detect::Feature> features,
                                     Vec2 expected_px) const noexcept;
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  StopAndGoConfig config_;
  bool have_target_ = false;
  bool step_done_ = false;
  Vec2 target_px_;
  Vec2 target_at_um_{kNaN, kNaN};  // the stage's position when target_px_ was seen
  calib::Mat2 image_px_per_um_;    // J: how the features move as the stage moves
  Vec2 target_size_px_;
  Vec2 start_px_;
  Vec2 reference_px_;
  double step_start_s_ = 0.0;
  double move_start_s_ = 0.0;   // the current move's (the step's, or a correction's)
  double held_since_s_ = -1.0;  // after the move: since when the error has stayed near held_error
  Vec2 held_error_um_;
  double window_since_s_ = -1.0;  // after the move: the window of correct_after_s under way
  double window_off_um_ = 0.0;    // |error| at its start
  double move_s_ = 0.0;
  double settled_since_s_ = -1.0;
  Vec2 error_um_;
  Vec2 v_ref_um_s_;
  Vec2 a_ref_um_s2_;
  std::uint64_t steps_ = 0;
  std::uint64_t corrections_ = 0;
};

}  // namespace kiloservo::control
