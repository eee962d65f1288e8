// SPDX-License-Identifier: MIT
// XyStage: the planar xy-table with two linear-motor axes, the plant of the closed loop.
//
// Per axis, in SI units inside (m, s, N):
//   m·ẍ = sat(u) + κ·sat(u_other) − c·ẋ − F_c·tanh(ẋ / v_s) − A·sin(2π x / p + φ) + w
// sat() clips the motor's command to ±force_limit_n; κ is the cross-coupling (a fraction of each
// motor's force acting on the other axis); c the viscous and F_c the Coulomb friction; w a seeded
// white disturbance (σ force_noise_n, drawn per integration step, held over it).
//
// Stick–slip: Coulomb friction is smoothed by tanh over the stick velocity v_s (default 50 µm/s).
// Above a few v_s it is the full ±F_c (slip); near rest it acts as a very large viscous term
// F_c/v_s (6000 N·s/m at the default, against 5 N·s/m of real viscosity), so the stage brakes to
// rest within ~m·v_s/F_c (0.3 ms) once it is slow, and a force below F_c only makes it creep at
// v ≈ v_s·atanh(F/F_c) instead of sticking. That creep is the price of a model without a
// discontinuity (a fixed-step integrator cannot resolve a true stick/slip switch); the stiffness
// F_c/(m·v_s) is the plant's fastest pole, and validate(StageConfig) checks that the integration
// rate resolves it.
//
// Integration: classic RK4 with fixed steps of at most 1 / integration_rate_hz (default 20 kHz),
// the motor force held constant over each step() call (the controller's zero-order hold): the
// loop calls step() once per interval of constant command, e.g. up to the instant the next force
// is applied, then from there to the next frame. Local error per step is O(h⁵): at 20 kHz and the
// default plant, in slip or at rest, far below a nanometre (the tests against the analytic
// solutions hold to 1e-6 µm). The one thing the fixed step does not resolve is the stick→slip
// transient itself (it lasts ~m·v_s/F, microseconds): it leaves a velocity offset of the order of
// F_c·v_s/F — the smoothing's own effect — which decays viscously.
//
// Interface units: µm, µm/s, µm/s², N, s. Deterministic: the same config (seed) and the same
// sequence of calls give bit-identical states.
//
// Real-time contract: create() validates (may allocate its messages); reset() and step() are
// noexcept, allocate nothing, and take time proportional to the duration stepped.
#pragma once

#include <array>
#include <cstdint>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/random.hpp"
#include "kiloservo/core/vec2.hpp"
#include "kiloservo/sim/stage_config.hpp"

namespace kiloservo::sim {

enum class StageStatus : std::uint8_t {
  kOk,
  kSaturated,  // a motor command exceeded its force limit and was clipped
  kNonFinite,  // a NaN/infinite force (applied as zero) or duration (nothing done)
};

[[nodiscard]] const char* to_string(StageStatus status) noexcept;

class XyStage {
 public:
  static Expected<XyStage> create(const StageConfig& config);

  // Puts the stage at rest (or moving) at `position_um`, time `t_s`, the disturbance restarted.
  void reset(Vec2 position_um = {}, Vec2 velocity_um_s = {}, double t_s = 0.0) noexcept;

  // Advances by `duration_s` with the motor commands `force_n` held (zero-order hold).
  StageStatus step(Vec2 force_n, double duration_s) noexcept;

  [[nodiscard]] double time_s() const noexcept { return t_s_; }
  [[nodiscard]] Vec2 position_um() const noexcept { return {x_[0] * 1e6, x_[1] * 1e6}; }
  [[nodiscard]] Vec2 velocity_um_s() const noexcept { return {v_[0] * 1e6, v_[1] * 1e6}; }
  // Acceleration at the current state under the last applied command (disturbance excluded).
  [[nodiscard]] Vec2 acceleration_um_s2() const noexcept;
  // The last command after the force limit (what the motors produced).
  [[nodiscard]] Vec2 applied_force_n() const noexcept { return {u_[0], u_[1]}; }
  // The friction force (viscous + smoothed Coulomb) of `axis` (0 = x, 1 = y) at a velocity.
  [[nodiscard]] double friction_n(int axis, double velocity_m_s) const noexcept;
  [[nodiscard]] const StageConfig& config() const noexcept { return config_; }
  [[nodiscard]] std::uint64_t saturations() const noexcept { return saturations_; }

 private:
  explicit XyStage(const StageConfig& config) noexcept;
  // Accelerations (m/s²) at position x, velocity v, with motor forces f (after coupling).
  void derivative(const std::array<double, 2>& x, const std::array<double, 2>& v,
                  const std::array<double, 2>& f, std::array<double, 2>& a) const noexcept;
  void rk4(double h, const std::array<double, 2>& f) noexcept;

  StageConfig config_;
  std::array<double, 2> mass_{};
  std::array<double, 2> inv_mass_{};
  std::array<double, 2> viscous_{};
  std::array<double, 2> coulomb_{};
  std::array<double, 2> inv_stick_{};  // 1 / stick velocity, s/m
  std::array<double, 2> limit_{};
  std::array<double, 2> cogging_{};
  std::array<double, 2> cogging_k_{};  // 2π / period, rad/m
  std::array<double, 2> cogging_phase_{};
  double max_step_s_ = 5e-5;
  std::array<double, 2> x_{};  // m
  std::array<double, 2> v_{};  // m/s
  std::array<double, 2> u_{};  // N, after the limit
  double t_s_ = 0.0;
  Xoshiro256pp rng_;
  NormalSampler normal_;
  std::uint64_t saturations_ = 0;
};

}  // namespace kiloservo::sim
