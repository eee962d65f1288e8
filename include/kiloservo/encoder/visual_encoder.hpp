// SPDX-License-Identifier: MIT
// VisualEncoder: the product as the stage's position encoder.
//
// Per frame it takes the detected feature centres (px) and the frame's time stamp (the middle of
// the exposure) and returns the camera's displacement over the product since the reference
// frame, in product µm (DESIGN.md: the camera moving +x makes the features move −x in the image),
// and its velocity.
//
// How. Each centre maps through the calibrated camera to a product offset d (µm from the point
// seen at the principal point). The position is predicted from the last two measurements
// (constant velocity); predicted position + d is then near a lattice site, whose index is the
// rounded quotient by the pitch and whose remainder is that feature's prediction error. The
// median error over the features is the frame's prediction error e; features whose error is
// farther than `match_gate`·pitch from e are outliers (spurious blobs). So are those of the rest
// whose error lies farther from e than both `reject_sigmas` robust standard deviations (1.4826 ×
// the median distance) and `min_tolerance_px`: centres the detector got wrong (a deformed
// feature, dust; at blur σ 2.5 px, a feature at the image border 0.26 px off). That gate is left
// out where it would keep fewer than `min_features`. Missing features (defects) and features
// entering or leaving the view simply are not there. The position is the least-squares estimate
// over the matched features: the prediction minus their mean error.
//
// The aliasing guard. A prediction error beyond half a pitch would round to the neighbouring
// site: the position would slip by a whole pitch and look fine. So the encoder faults, and stays
// faulted (latched) until home(), whenever that could happen:
//   overspeed            the predicted motion per frame (the predicted velocity over the shortest
//                        of this frame interval and the last 16 measured ones: a gap of frames
//                        that did not arrive, or that a stalled camera spread out, is not one
//                        frame) exceeds `max_motion_fraction` (0.45) of a pitch on an axis: the
//                        next frames are too close to the ambiguity;
//   prediction_uncertain the prediction's uncertainty on an axis, a_max·τ(τ + dt)/2 + noise (τ
//                        the time since the last measurement, a_max `max_acceleration_um_s2`),
//                        exceeds `max_uncertainty_fraction` (0.4) of that axis' pitch (features
//                        lost too long; the lattice's ambiguity is per axis);
//   implausible_motion   the measured prediction error exceeds that uncertainty: the stage moved
//                        in a way the acceleration bound excludes, possibly by a whole pitch.
// The commanded motion. A loop that knows its own force command (through the plant model) gives
// the acceleration it commands with set_acceleration(a, from_t): the prediction then adds the
// commanded motion since the last measurement (piecewise-constant accelerations, integrated
// exactly), the velocity estimate drops the lag that known acceleration causes, and the a_max
// term above is replaced, per axis, by the bound on what the model does not explain:
//   model_error_um_s2 · τ(τ + dt)/2 + model_error_fraction · (A · τ·dt/2 + D(τ)),
// `model_error_um_s2` an acceleration the model lacks (2 m/s² standalone; the closed loop sets it
// from control.model_error_n over the lighter axis' mass, 0.5 m/s² by default), and
// `model_error_fraction` (25 %) a relative error of every commanded acceleration: A the largest
// commanded on that axis before the last measurement (the velocity estimate's share) and D(τ) the
// commanded motion since, of |a| integrated exactly (the double integral). For a constant command
// that is fraction·|a|·τ(τ + dt)/2; a brake that ends where it stops the stage adds only the
// motion it commanded, not its deceleration over the whole gap. The uncertainty then grows with
// that residual, not with the whole acceleration: frames that do not come (lost packets, a
// stalled camera) stay within the guard for longer (at 1 kHz about 5 with 2 m/s², 12 with the
// loop's 0.5 m/s² at constant velocity, 8 in an 8 m/s² stop-and-go move; 2 without a model),
// and the guard still latches once even a model error of that size could alias. A command sent
// at another time than planned is moved there with retime_acceleration().
// Without set_acceleration since home(), nothing changes.
//
// Until the velocity is known (the frame after the reference, unless home() was given it) the
// plausible error is the overspeed limit. A frame with fewer than `min_features` matched features
// returns too_few_features and coasts on the prediction (not latched: the uncertainty check
// bounds how long). Only `ok` positions are measurements.
//
// Real-time contract: create() validates and allocates; step() is noexcept, allocates nothing
// and takes time linear in the number of centres.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "kiloservo/calib/telecentric_camera.hpp"
#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/vec2.hpp"
#include "kiloservo/detect/feature_detector.hpp"

namespace kiloservo::encoder {

struct EncoderConfig {
  double pitch_x_um = 240.0;
  double pitch_y_um = 115.0;
  int min_features = 3;
  int max_features = 1024;                // centres beyond this many are ignored
  double match_gate = 0.15;               // outlier gate, fraction of the pitch
  double max_motion_fraction = 0.45;      // overspeed: predicted motion per frame / pitch
  double max_uncertainty_fraction = 0.4;  // prediction uncertainty / pitch
  double max_acceleration_um_s2 = 1e7;    // 10 m/s²: bounds the plausible prediction error
  double position_noise_um = 1.0;         // added to the plausible prediction error
  double model_error_um_s2 = 2e6;         // with set_acceleration: unexplained acceleration bound
  double model_error_fraction = 0.25;     // ... + this fraction of the commanded acceleration
  double reject_sigmas = 5.0;             // consistency gate, robust standard deviations (0: none)
  double min_tolerance_px = 0.05;         // ... never closer than this (in the image)
};

// Every violation, one line each: "encoder: pitch_x_um = 0: must be > 0".
Error validate(const EncoderConfig& config);

enum class EncoderStatus : std::uint8_t {
  ok,
  not_referenced,        // no reference frame yet (too few features to set the origin)
  too_few_features,      // position predicted, not measured
  overspeed,             // latched
  prediction_uncertain,  // latched
  implausible_motion,    // latched
  lost,                  // a latched fault earlier: home() again
  bad_time,              // the time stamp does not increase
};
inline constexpr std::size_t kEncoderStatusCount = 8;

// "ok", "overspeed", ...: the names `kiloservo encode` prints.
const char* to_string(EncoderStatus status) noexcept;

struct EncoderOutput {
  Vec2 position_um;  // measured when ok, else predicted
  Vec2 velocity_um_s;
  double t_s = 0.0;
  int matched = 0;               // features used
  int outliers = 0;              // centres off the lattice or apart from the others
  Vec2 prediction_error_um;      // e: measured minus predicted, before the update
  double residual_rms_um = 0.0;  // matched features about their mean
  EncoderStatus status = EncoderStatus::not_referenced;
};

class VisualEncoder {
 public:
  static Expected<VisualEncoder> create(const EncoderConfig& config,
                                        const calib::TelecentricCamera& camera);

  // The next frame becomes the reference, at `position_um`; with `velocity_um_s` if known.
  void home(Vec2 position_um = {}) noexcept;
  void home(Vec2 position_um, Vec2 velocity_um_s) noexcept;

  EncoderStatus step(std::span<const Vec2> centres_px, double t_s) noexcept;
  EncoderStatus step(std::span<const detect::Feature> features, double t_s) noexcept;

  [[nodiscard]] const EncoderOutput& output() const noexcept { return out_; }
  [[nodiscard]] bool referenced() const noexcept { return referenced_; }
  [[nodiscard]] bool faulted() const noexcept { return latched_; }
  // The acceleration commanded from `from_t_s` on (µm/s², the loop's force through the plant
  // model), until the next call or, per axis, for `for_s` (a brake that ends where it stops the
  // stage); see "The commanded motion" above. Allocation-free.
  void set_acceleration(Vec2 acceleration_um_s2, double from_t_s,
                        Vec2 for_s = {std::numeric_limits<double>::infinity(),
                                      std::numeric_limits<double>::infinity()}) noexcept;
  // The last acceleration set acts from `from_t_s` instead: its command went out then (late,
  // after a stall), and what was commanded before it acted until then.
  void retime_acceleration(double from_t_s) noexcept;
  // The predicted stage position at time t_s (the last measurement when no velocity is known).
  [[nodiscard]] Vec2 predict_um(double t_s) const noexcept;
  // The predicted velocity at t_s (with the commanded acceleration, if given).
  [[nodiscard]] Vec2 predict_velocity_um_s(double t_s) const noexcept;
  // The prediction's uncertainty at t_s (µm, the guard's figure; infinite before the velocity is
  // known).
  [[nodiscard]] Vec2 uncertainty_um(double t_s) const noexcept;
  // How far the features are predicted to move in the image from the last frame to t_s.
  [[nodiscard]] Vec2 predicted_image_shift_px(double t_s) const noexcept;
  // Frames per status since construction.
  [[nodiscard]] const std::array<std::uint64_t, kEncoderStatusCount>& counts() const noexcept {
    return counts_;
  }
  [[nodiscard]] const EncoderConfig& config() const noexcept { return config_; }
  [[nodiscard]] const calib::TelecentricCamera& camera() const noexcept { return camera_; }

 private:
  VisualEncoder(const EncoderConfig& config, const calib::TelecentricCamera& camera);
  EncoderStatus finish(EncoderStatus status) noexcept;
  // The commanded motion since the last measurement, up to t_s: displacement beyond the
  // velocity's, and velocity change (`magnitude`: of |a|, the bound on what a relative error of
  // the accelerations can move).
  void known_motion(double t_s, Vec2& dx_um, Vec2& dv_um_s, bool magnitude = false) const noexcept;
  void restart_known_motion(double t_s) noexcept;
  EncoderStatus reference(std::size_t n) noexcept;
  EncoderStatus measure_prepared(std::size_t n, double t_s) noexcept;
  int match(std::size_t n, Vec2 predicted, Vec2& mean_error, double& rms) noexcept;

  EncoderConfig config_;
  calib::TelecentricCamera camera_;
  Vec2 pitch_um_;
  // Per-centre scratch.
  std::vector<Vec2> offset_um_;  // d: product offset of each centre
  std::vector<Vec2> error_um_;   // r: its lattice remainder
  std::vector<double> sort_;     // median scratch
  Vec2 floor_um_;                // min_tolerance_px in product µm, per axis
  bool referenced_ = false;
  bool latched_ = false;
  bool velocity_known_ = false;
  Vec2 home_um_;
  Vec2 home_velocity_um_s_;
  bool home_velocity_known_ = false;
  Vec2 lattice_offset_um_;  // stage = site·pitch − d + lattice_offset
  Vec2 last_um_;            // last measurement and its time
  double last_t_s_ = 0.0;
  double last_dt_s_ = 0.0;                // between the last two measurements
  std::array<double, 16> recent_dt_s_{};  // the last 16 of those (the overspeed's frame interval)
  std::size_t n_recent_dt_ = 0, next_recent_dt_ = 0;
  Vec2 velocity_um_s_;
  double previous_t_s_ = 0.0;  // the last frame's time stamp, measured or not
  Vec2 previous_um_;           // the last frame's position, measured or predicted
  // The commanded motion (set_acceleration): accelerations from their start times on, kept from
  // the last measurement (whose time may come after some of them: frames late after a stall).
  struct Segment {
    double t_s = 0.0;
    Vec2 a_um_s2;
    Vec2 for_s;  // per axis, how long it acts (then none)
  };
  static constexpr std::size_t kSegments = 32;
  bool model_ = false;
  std::array<Segment, kSegments> segments_{};
  std::size_t n_segments_ = 0;
  Vec2 a_known_max_before_;  // per axis, the largest commanded before the last measurement
  EncoderOutput out_;
  std::array<std::uint64_t, kEncoderStatusCount> counts_{};
};

}  // namespace kiloservo::encoder
