// SPDX-License-Identifier: MIT
#include "kiloservo/sim/xy_stage.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace kiloservo::sim {

const char* to_string(StageStatus status) noexcept {
  switch (status) {
    case StageStatus::kOk:
      return "ok";
    case StageStatus::kSaturated:
      return "saturated";
    case StageStatus::kNonFinite:
      return "non-finite";
  }
  return "unknown";
}

Expected<XyStage> XyStage::create(const StageConfig& config) {
  Error errors = validate(config);
  if (!errors.empty()) return errors;
  return XyStage(config);
}

XyStage::XyStage(const StageConfig& config) noexcept : config_(config), rng_(config.seed, 0x57a6e) {
  const AxisConfig* axes[2] = {&config.x, &config.y};
  for (std::size_t i = 0; i < 2; ++i) {
    const AxisConfig& a = *axes[i];
    mass_[i] = a.mass_kg;
    inv_mass_[i] = 1.0 / a.mass_kg;
    viscous_[i] = a.viscous_n_s_per_m;
    coulomb_[i] = a.coulomb_n;
    inv_stick_[i] = 1.0 / (a.stick_velocity_um_s * 1e-6);
    limit_[i] = a.force_limit_n;
    cogging_[i] = a.cogging_n;
    cogging_k_[i] = 2.0 * std::numbers::pi / (a.cogging_period_um * 1e-6);
    cogging_phase_[i] = a.cogging_phase_deg * std::numbers::pi / 180.0;
  }
  max_step_s_ = 1.0 / config.integration_rate_hz;
}

void XyStage::reset(Vec2 position_um, Vec2 velocity_um_s, double t_s) noexcept {
  x_ = {position_um.x * 1e-6, position_um.y * 1e-6};
  v_ = {velocity_um_s.x * 1e-6, velocity_um_s.y * 1e-6};
  u_ = {0.0, 0.0};
  t_s_ = t_s;
  rng_.reseed(config_.seed, 0x57a6e);
  saturations_ = 0;
}

double XyStage::friction_n(int axis, double velocity_m_s) const noexcept {
  const auto i = static_cast<std::size_t>(axis);
  return viscous_[i] * velocity_m_s + coulomb_[i] * std::tanh(velocity_m_s * inv_stick_[i]);
}

void XyStage::derivative(const std::array<double, 2>& x, const std::array<double, 2>& v,
                         const std::array<double, 2>& f, std::array<double, 2>& a) const noexcept {
  for (std::size_t i = 0; i < 2; ++i) {
    double force = f[i] - viscous_[i] * v[i] - coulomb_[i] * std::tanh(v[i] * inv_stick_[i]);
    if (cogging_[i] != 0.0)
      force -= cogging_[i] * std::sin(cogging_k_[i] * x[i] + cogging_phase_[i]);
    a[i] = force * inv_mass_[i];
  }
}

void XyStage::rk4(double h, const std::array<double, 2>& f) noexcept {
  std::array<double, 2> a1, a2, a3, a4, xt, vt;
  const std::array<double, 2> v1 = v_;
  derivative(x_, v_, f, a1);
  for (std::size_t i = 0; i < 2; ++i) {
    xt[i] = x_[i] + 0.5 * h * v1[i];
    vt[i] = v_[i] + 0.5 * h * a1[i];
  }
  const std::array<double, 2> v2 = vt;
  derivative(xt, vt, f, a2);
  for (std::size_t i = 0; i < 2; ++i) {
    xt[i] = x_[i] + 0.5 * h * v2[i];
    vt[i] = v_[i] + 0.5 * h * a2[i];
  }
  const std::array<double, 2> v3 = vt;
  derivative(xt, vt, f, a3);
  for (std::size_t i = 0; i < 2; ++i) {
    xt[i] = x_[i] + h * v3[i];
    vt[i] = v_[i] + h * a3[i];
  }
  const std::array<double, 2> v4 = vt;
  derivative(xt, vt, f, a4);
  for (std::size_t i = 0; i < 2; ++i) {
    x_[i] += h / 6.0 * (v1[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
    v_[i] += h / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
  }
}

StageStatus XyStage::step(Vec2 force_n, double duration_s) noexcept {
  if (!std::isfinite(duration_s) || duration_s < 0.0) return StageStatus::kNonFinite;
  StageStatus status = StageStatus::kOk;
  std::array<double, 2> command = {force_n.x, force_n.y};
  for (std::size_t i = 0; i < 2; ++i) {
    if (!std::isfinite(command[i])) {
      command[i] = 0.0;
      status = StageStatus::kNonFinite;
    } else if (std::abs(command[i]) > limit_[i]) {
      command[i] = std::clamp(command[i], -limit_[i], limit_[i]);
      if (status == StageStatus::kOk) status = StageStatus::kSaturated;
      ++saturations_;
    }
  }
  u_ = command;
  if (duration_s == 0.0) return status;
  const std::array<double, 2> motor = {u_[0] + config_.coupling * u_[1],
                                       u_[1] + config_.coupling * u_[0]};
  const auto steps = static_cast<std::uint64_t>(std::ceil(duration_s / max_step_s_ - 1e-9));
  const std::uint64_t n = std::max<std::uint64_t>(steps, 1);
  const double h = duration_s / static_cast<double>(n);
  const double noise = config_.force_noise_n;
  for (std::uint64_t k = 0; k < n; ++k) {
    if (noise > 0.0) {
      const std::array<double, 2> f = {motor[0] + noise * normal_(rng_),
                                       motor[1] + noise * normal_(rng_)};
      rk4(h, f);
    } else {
      rk4(h, motor);
    }
  }
  t_s_ += duration_s;
  return status;
}

Vec2 XyStage::acceleration_um_s2() const noexcept {
  const std::array<double, 2> motor = {u_[0] + config_.coupling * u_[1],
                                       u_[1] + config_.coupling * u_[0]};
  std::array<double, 2> a;
  derivative(x_, v_, motor, a);
  return {a[0] * 1e6, a[1] * 1e6};
}

}  // namespace kiloservo::sim
