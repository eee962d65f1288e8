// SPDX-License-Identifier: MIT
#include "kiloservo/control/pid.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace kiloservo::control {

PidGains tune(const ControlConfig& config, const sim::AxisConfig& axis) {
  const double wc = 2.0 * std::numbers::pi * config.crossover_hz;
  const double wz = wc / config.lead_ratio;
  const double wi = wc / config.integral_ratio;
  PidGains g;
  g.kp_n_per_m = axis.mass_kg * wc * wc / std::sqrt(1.0 + config.lead_ratio * config.lead_ratio);
  g.kd_n_s_per_m = g.kp_n_per_m / wz;
  g.ki_n_per_m_s = g.kp_n_per_m * wi;
  g.filter_rad_s = config.filter_ratio * wc;
  g.tracking_time_s = std::sqrt((1.0 / wi) * (1.0 / wz));
  g.force_limit_n = axis.force_limit_n;
  return g;
}

FeedForwardModel feedforward_model(const sim::AxisConfig& axis) {
  return {axis.mass_kg, axis.viscous_n_s_per_m, axis.coulomb_n, axis.stick_velocity_um_s};
}

AxisController::AxisController(const PidGains& gains, const FeedForwardModel& model,
                               double frame_period_s, bool feedforward) noexcept
    : gains_(gains),
      model_(model),
      dt_s_(frame_period_s),
      alpha_(std::exp(-gains.filter_rad_s * frame_period_s)),
      use_ff_(feedforward) {}

void AxisController::reset() noexcept {
  integral_ = 0.0;
  derivative_ = 0.0;
  last_error_m_ = 0.0;
  have_last_ = false;
  out_ = 0.0;
  ff_ = 0.0;
}

double AxisController::feedforward(double v_ref_m_s, double a_ref_m_s2) const noexcept {
  return model_.mass_kg * a_ref_m_s2 + model_.viscous_n_s_per_m * v_ref_m_s +
         model_.coulomb_n * std::tanh(v_ref_m_s / (model_.stick_velocity_um_s * 1e-6));
}

AxisStatus AxisController::step(double error_um, double v_ref_um_s, double a_ref_um_s2) noexcept {
  if (!std::isfinite(error_um) || !std::isfinite(v_ref_um_s) || !std::isfinite(a_ref_um_s2)) {
    out_ = 0.0;
    return AxisStatus::kNonFinite;
  }
  const double e = error_um * 1e-6;
  const double de = have_last_ ? (e - last_error_m_) / dt_s_ : 0.0;
  derivative_ = alpha_ * derivative_ + gains_.kd_n_s_per_m * (1.0 - alpha_) * de;
  ff_ = use_ff_ ? feedforward(v_ref_um_s * 1e-6, a_ref_um_s2 * 1e-6) : 0.0;
  const double integral = integral_ + dt_s_ * gains_.ki_n_per_m_s * e;
  const double u = gains_.kp_n_per_m * e + integral + derivative_ + ff_;
  out_ = std::clamp(u, -gains_.force_limit_n, gains_.force_limit_n);
  integral_ = integral + dt_s_ * (out_ - u) / gains_.tracking_time_s;
  last_error_m_ = e;
  have_last_ = true;
  return out_ != u ? AxisStatus::kSaturated : AxisStatus::kOk;
}

}  // namespace kiloservo::control
