// SPDX-License-Identifier: MIT
#include "kiloservo/control/stop_and_go.hpp"

#include <algorithm>
#include <cmath>

namespace kiloservo::control {
namespace {

constexpr double kPeakQuinticAcceleration = 5.773502691896258;  // max s''(τ) of 10τ³−15τ⁴+6τ⁵

struct Quintic {
  double s, ds, dds;
};

Quintic quintic(double tau) noexcept {
  const double t2 = tau * tau, t3 = t2 * tau;
  return {t3 * (10.0 - 15.0 * tau + 6.0 * t2), 30.0 * t2 * (1.0 - 2.0 * tau + t2),
          60.0 * tau - 180.0 * t2 + 120.0 * t3};
}

bool finite(Vec2 v) noexcept { return std::isfinite(v.x) && std::isfinite(v.y); }

}  // namespace

const char* to_string(StopAndGoStatus status) noexcept {
  switch (status) {
    case StopAndGoStatus::kMoving:
      return "moving";
    case StopAndGoStatus::kSettling:
      return "settling";
    case StopAndGoStatus::kStepDone:
      return "step-done";
    case StopAndGoStatus::kNoTarget:
      return "no-target";
    case StopAndGoStatus::kLostTarget:
      return "lost-target";
    case StopAndGoStatus::kTimeout:
      return "step-timeout";
    case StopAndGoStatus::kNonFinite:
      return "non-finite";
  }
  return "unknown";
}

StopAndGoConfig stop_and_go_config(const ControlConfig& control, const calib::CameraParams& camera,
                                   double frame_period_s, double exposure_s) {
  StopAndGoConfig c;
  c.actuation_delay_s = sample_to_force_delay_s(control, exposure_s);
  c.frame_period_s = frame_period_s;
  c.centre_px = camera.principal_point_px;
  if (auto model = calib::TelecentricCamera::create(camera)) {
    const calib::Mat2 m = model->image_to_product();
    const double k = -control.calibration_scale;  // features move against the stage
    c.stage_um_per_px = {k * m.a, k * m.b, k * m.c, k * m.d};
  }
  c.step_acceleration_m_s2 = control.step_acceleration_m_s2;
  c.min_move_s = control.min_move_s;
  c.settle_tolerance_um = control.settle_tolerance_um;
  c.dwell_s = control.dwell_s;
  c.max_step_s = control.max_step_s;
  c.correct_after_s = control.correct_after_s;
  return c;
}

Expected<StopAndGo> StopAndGo::create(const StopAndGoConfig& config) {
  Error errors;
  auto num = io::format_number;
  const double det = config.stage_um_per_px.det();
  if (!std::isfinite(det) || std::abs(det) < 1e-12) {
    errors.add("stop-and-go: stage_um_per_px determinant = " + num(det) +
               ": must be finite and non-zero");
  }
  if (!finite(config.centre_px)) errors.add("stop-and-go: centre_px: must be finite");
  if (config.direction != 1 && config.direction != -1) {
    errors.add("stop-and-go: direction = " + std::to_string(config.direction) +
               ": must be +1 or -1");
  }
  if (!(config.step_acceleration_m_s2 > 0.0)) {
    errors.add("stop-and-go: step_acceleration_m_s2 = " + num(config.step_acceleration_m_s2) +
               ": must be positive");
  }
  if (!(config.min_move_s > 0.0)) {
    errors.add("stop-and-go: min_move_s = " + num(config.min_move_s) + ": must be positive");
  }
  if (!(config.settle_tolerance_um > 0.0)) {
    errors.add("stop-and-go: settle_tolerance_um = " + num(config.settle_tolerance_um) +
               ": must be positive");
  }
  if (!(config.frame_period_s > 0.0) || !(config.frame_period_s < 1.0)) {
    errors.add("stop-and-go: frame_period_s = " + num(config.frame_period_s) +
               ": must be in (0, 1)");
  }
  if (!(config.actuation_delay_s >= 0.0) || !(config.actuation_delay_s < 1.0)) {
    errors.add("stop-and-go: actuation_delay_s = " + num(config.actuation_delay_s) +
               ": must be in [0, 1)");
  }
  if (!(config.dwell_s >= 0.0)) {
    errors.add("stop-and-go: dwell_s = " + num(config.dwell_s) + ": must not be negative");
  }
  if (!(config.max_step_s > config.min_move_s)) {
    errors.add("stop-and-go: max_step_s = " + num(config.max_step_s) +
               ": must exceed min_move_s = " + num(config.min_move_s));
  }
  if (!(config.correct_after_s > 0.0)) {
    errors.add("stop-and-go: correct_after_s = " + num(config.correct_after_s) +
               ": must be positive");
  }
  if (!errors.empty()) return errors;
  return StopAndGo(config);
}

void StopAndGo::reset() noexcept {
  have_target_ = false;
  step_done_ = false;
  target_at_um_ = {kNaN, kNaN};
  settled_since_s_ = -1.0;
  steps_ = 0;
  corrections_ = 0;
  error_um_ = v_ref_um_s_ = a_ref_um_s2_ = {};
}

const detect::Feature* StopAndGo::find_target(std::span<const detect::Feature> features,
                                              Vec2 expected_px) const noexcept {
  // Neighbours along the row are a pitch (more than a feature's width) apart: a gate of 0.4 of
  // the feature's size cannot confuse them, and admits motion up to 0.4 width per frame.
  const double gate_x = 0.4 * target_size_px_.x, gate_y = 0.4 * target_size_px_.y;
  const detect::Feature* best = nullptr;
  double best_d = 1e300;
  for (const auto& f : features) {
    const Vec2 d = f.centre_px - expected_px;
    if (!finite(f.centre_px) || std::abs(d.x) > gate_x || std::abs(d.y) > gate_y) continue;
    if (norm(d) < best_d) {
      best_d = norm(d);
      best = &f;
    }
  }
  return best;
}

bool StopAndGo::take_next(double t_s, std::span<const detect::Feature> features) noexcept {
  const calib::Mat2& J = config_.stage_um_per_px;
  const auto dir = static_cast<double>(config_.direction);
  const detect::Feature* best = nullptr;
  double best_key = 1e300;
  // The row: the current target's, or at the first step the one nearest the image centre.
  double row_y = target_px_.y;
  if (!have_target_) {
    double nearest = 1e300;
    for (const auto& f : features) {
      const double dy = std::abs(f.centre_px.y - config_.centre_px.y);
      if (finite(f.centre_px) && dy < nearest) {
        nearest = dy;
        row_y = f.centre_px.y;
      }
    }
  }
  for (const auto& f : features) {
    if (!finite(f.centre_px)) continue;
    if (std::abs(f.centre_px.y - row_y) > 0.5 * f.box.height) continue;
    const Vec2 d_um = J * (config_.centre_px - f.centre_px);  // the stage move that centres it
    const double width_um = f.box.width * std::hypot(J.a, J.c);
    // Ahead: the first step may take a feature already near the centre, later ones the next.
    const double min_ahead = have_target_ ? 0.5 * width_um : -0.25 * width_um;
    const double ahead = d_um.x * dir;
    if (ahead > min_ahead && ahead < best_key) {
      best_key = ahead;
      best = &f;
    }
  }
  if (best == nullptr) return false;
  have_target_ = true;
  step_done_ = false;
  settled_since_s_ = -1.0;
  target_px_ = best->centre_px;
  target_size_px_ = {static_cast<double>(best->box.width), static_cast<double>(best->box.height)};
  start_px_ = best->centre_px;
  begin_move(t_s);
  step_start_s_ = move_start_s_;
  ++steps_;
  return true;
}

void StopAndGo::begin_move(double t_s) noexcept {
  const double distance_m = norm(config_.stage_um_per_px * (config_.centre_px - start_px_)) * 1e-6;
  move_start_s_ = t_s + config_.actuation_delay_s;
  held_since_s_ = -1.0;
  window_since_s_ = -1.0;
  move_s_ = std::max(config_.min_move_s, std::sqrt(kPeakQuinticAcceleration * distance_m /
                                                   config_.step_acceleration_m_s2));
}

double StopAndGo::plan(double t_s, Vec2 target_px) noexcept {
  const calib::Mat2& J = config_.stage_um_per_px;
  const double tau = std::clamp((t_s - move_start_s_) / move_s_, 0.0, 1.0);
  const Vec2 span = config_.centre_px - start_px_;
  reference_px_ = start_px_ + quintic(tau).s * span;
  error_um_ = J * (reference_px_ - target_px);
  // Mean velocity and acceleration of the plan over the interval this frame's force acts.
  const double T = config_.frame_period_s;
  const double t0 = t_s + config_.actuation_delay_s - move_start_s_;
  const Quintic q0 = quintic(std::clamp(t0 / move_s_, 0.0, 1.0));
  const Quintic q1 = quintic(std::clamp((t0 + T) / move_s_, 0.0, 1.0));
  v_ref_um_s_ = J * (((q1.s - q0.s) / T) * span);
  a_ref_um_s2_ = J * (((q1.ds - q0.ds) / (move_s_ * T)) * span);
  return tau;
}

Vec2 StopAndGo::expected_target_px(Vec2 position_um) const noexcept {
  const Vec2 moved = position_um - target_at_um_;
  return finite(moved) ? target_px_ + image_px_per_um_ * moved : Vec2{kNaN, kNaN};
}

StopAndGoStatus StopAndGo::predict(double t_s, Vec2 position_um) noexcept {
  const Vec2 expected = expected_target_px(position_um);
  if (!std::isfinite(t_s) || !finite(expected)) return StopAndGoStatus::kNonFinite;
  if (!have_target_ || step_done_) {  // between steps: nothing to follow, the force held
    error_um_ = v_ref_um_s_ = a_ref_um_s2_ = {};
    return StopAndGoStatus::kSettling;
  }
  // Not settling on a prediction: the dwell needs measurements.
  const double tau = plan(t_s, expected);
  return tau < 1.0 ? StopAndGoStatus::kMoving : StopAndGoStatus::kSettling;
}

StopAndGoStatus StopAndGo::step(double t_s, std::span<const detect::Feature> features,
                                Vec2 position_um) noexcept {
  error_um_ = v_ref_um_s_ = a_ref_um_s2_ = {};
  if (!std::isfinite(t_s)) return StopAndGoStatus::kNonFinite;
  if (!have_target_ || step_done_) {
    if (!take_next(t_s, features)) return StopAndGoStatus::kNoTarget;
  } else {
    const Vec2 expected = expected_target_px(position_um);
    const detect::Feature* f = find_target(features, finite(expected) ? expected : target_px_);
    if (f == nullptr) return StopAndGoStatus::kLostTarget;
    target_px_ = f->centre_px;
  }
  target_at_um_ = position_um;
  const double tau = plan(t_s, target_px_);
  if (tau < 1.0) return StopAndGoStatus::kMoving;
  if (norm(error_um_) <= config_.settle_tolerance_um) {
    if (settled_since_s_ < 0.0) settled_since_s_ = t_s;
    if (t_s - settled_since_s_ >= config_.dwell_s - 1e-9) {
      step_done_ = true;
      return StopAndGoStatus::kStepDone;
    }
  } else {
    settled_since_s_ = -1.0;
  }
  if (t_s - step_start_s_ > config_.max_step_s) return StopAndGoStatus::kTimeout;
  // Held: the error has not moved by more than the tolerance since held_since_s_ (a stage still
  // on its way, say back from an overshoot, is left to the controllers).
  if (held_since_s_ < 0.0 || norm(error_um_ - held_error_um_) > config_.settle_tolerance_um) {
    held_since_s_ = t_s;
    held_error_um_ = error_um_;
  }
  // Or closing too slowly: over the last window of correct_after_s the error came closer by less
  // than it is still off the tolerance, so it would not settle within the next (a stage creeping
  // back from an overshoot on a force that friction nearly holds: after a 2 ms hold-up of the
  // loop mid-move, 21 µm over, it crept back for 0.45 s and the step timed out).
  const double off_um = norm(error_um_);
  bool creeping = false;
  if (window_since_s_ < 0.0) {
    window_since_s_ = t_s;
    window_off_um_ = off_um;
  } else if (t_s - window_since_s_ >= config_.correct_after_s - 1e-9) {
    creeping = window_off_um_ - off_um < off_um - config_.settle_tolerance_um;
    window_since_s_ = t_s;
    window_off_um_ = off_um;
  }
  if (settled_since_s_ < 0.0 && (creeping || t_s - held_since_s_ >= config_.correct_after_s)) {
    // Held off the centre by friction, or nearly: a correction move from where the target is.
    start_px_ = target_px_;
    begin_move(t_s);
    ++corrections_;
    plan(t_s, target_px_);
    return StopAndGoStatus::kMoving;
  }
  return StopAndGoStatus::kSettling;
}

}  // namespace kiloservo::control
