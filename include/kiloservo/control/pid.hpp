// SPDX-License-Identifier: MIT
// AxisController: one axis's PID with anti-windup and model feed-forward, run once per frame.
//
// Discrete law (frame period T, error e = reference − measured, in metres inside):
//   P_k = kp·e_k
//   D_k = α·D_{k−1} + kd·(1 − α)·(e_k − e_{k−1}) / T      α = exp(−ω_f·T): a first-order
//                                                          low-pass on the derivative
//   I'_k = I_{k−1} + T·ki·e_k
//   u_k = P_k + I'_k + D_k + FF_k,   FF_k = m·a_ref + c·v_ref + F_c·tanh(v_ref / v_s)
//   out = clamp(u_k, ±force_limit)
//   I_k = I'_k + T·(out − u_k) / T_t                        back-calculation anti-windup
// Anti-windup is back-calculation (Åström–Hägglund): while the output is clipped, the integral is
// pulled towards the value that would just reach the limit, with time constant
// T_t = sqrt(T_i·T_d) (T_i = kp/ki, T_d = kd/kp), so it unwinds within a few T_t of leaving
// saturation instead of overshooting by the area it accumulated. The linear part is
// C(z) = kp + ki·T·z/(z − 1) + kd·(1 − α)/T·(z − 1)/(z − α) (loop_margins.hpp analyses exactly
// this C(z) against the sampled plant with its delay).
//
// The feed-forward uses the nominal plant (mass, viscous and Coulomb friction of [stage]); with
// it the PID only corrects what the model misses, and the tracking error at constant velocity is
// set by the noise and the unmodelled forces, not by the loop gain.
//
// Real-time contract: step() is noexcept, allocates nothing; a NaN in any input gives output 0
// and status kNonFinite, and leaves the controller's state as it was.
#pragma once

#include <cstdint>

#include "kiloservo/control/control_config.hpp"
#include "kiloservo/sim/stage_config.hpp"

namespace kiloservo::control {

struct PidGains {
  double kp_n_per_m = 0.0;
  double ki_n_per_m_s = 0.0;  // N/(m·s)
  double kd_n_s_per_m = 0.0;
  double filter_rad_s = 1e4;  // derivative low-pass corner ω_f
  double tracking_time_s = 1e-2;
  double force_limit_n = 40.0;
};

// The plant model the feed-forward uses.
struct FeedForwardModel {
  double mass_kg = 0.0;
  double viscous_n_s_per_m = 0.0;
  double coulomb_n = 0.0;
  double stick_velocity_um_s = 50.0;
};

// Gains for one axis from the loop shape: PD zero at ω_c/lead_ratio, integral corner at
// ω_c/integral_ratio, derivative filter at filter_ratio·ω_c, and kp set so that the PD part alone
// has |C(jω_c)·1/(m·(jω_c)²)| = 1: kp = m·ω_c² / sqrt(1 + lead_ratio²).
PidGains tune(const ControlConfig& config, const sim::AxisConfig& axis);
FeedForwardModel feedforward_model(const sim::AxisConfig& axis);

enum class AxisStatus : std::uint8_t { kOk, kSaturated, kNonFinite };

class AxisController {
 public:
  AxisController() = default;
  AxisController(const PidGains& gains, const FeedForwardModel& model, double frame_period_s,
                 bool feedforward) noexcept;

  void reset() noexcept;
  // One frame: error (reference − measured) in µm, the reference's velocity (µm/s) and
  // acceleration (µm/s²) for the feed-forward. Returns the status; force_n() is the command.
  AxisStatus step(double error_um, double v_ref_um_s, double a_ref_um_s2) noexcept;

  [[nodiscard]] double force_n() const noexcept { return out_; }
  [[nodiscard]] double feedforward_n() const noexcept { return ff_; }
  [[nodiscard]] double integral_n() const noexcept { return integral_; }
  [[nodiscard]] const PidGains& gains() const noexcept { return gains_; }
  // The feed-forward force for a reference velocity and acceleration (SI), public for tests.
  [[nodiscard]] double feedforward(double v_ref_m_s, double a_ref_m_s2) const noexcept;

 private:
  PidGains gains_;
  FeedForwardModel model_;
  double dt_s_ = 1e-3;
  double alpha_ = 0.0;
  bool use_ff_ = true;
  double integral_ = 0.0;
  double derivative_ = 0.0;
  double last_error_m_ = 0.0;
  bool have_last_ = false;
  double out_ = 0.0;
  double ff_ = 0.0;
};

}  // namespace kiloservo::control
