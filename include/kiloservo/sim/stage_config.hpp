// SPDX-License-Identifier: MIT
// StageConfig: the xy-table's two linear-motor axes (DESIGN.md's default plant), section [stage].
//
// Per axis: moving mass, viscous and Coulomb friction (smoothed over stick_velocity_um_s, see
// xy_stage.hpp), the motor's force limit and an optional cogging ripple. For the table: a
// cross-coupling of the two motors' forces, the integration rate of the plant, and a seeded
// white disturbance force. Every default is DESIGN.md's default stage (no cogging, no coupling,
// no disturbance).
#pragma once

#include <cstdint>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/io/config_schema.hpp"

namespace kiloservo::sim {

struct AxisConfig {
  double mass_kg = 1.0;
  double viscous_n_s_per_m = 5.0;
  double coulomb_n = 0.3;
  double force_limit_n = 40.0;
  double stick_velocity_um_s = 50.0;  // Coulomb friction = coulomb_n · tanh(v / this)
  double cogging_n = 0.0;             // amplitude of the cogging-force ripple
  double cogging_period_um = 1000.0;  // its spatial period (the magnet pitch)
  double cogging_phase_deg = 0.0;     // ripple = cogging_n · sin(2π x / period + phase)
};

struct StageConfig {
  AxisConfig x{2.0, 5.0, 0.3, 40.0};
  AxisConfig y{1.0, 5.0, 0.3, 40.0};
  // Fraction of each motor's force that acts on the other axis (a motor mounted askew by
  // asin(coupling)): F_x += coupling · u_y, F_y += coupling · u_x.
  double coupling = 0.0;
  double integration_rate_hz = 20000.0;  // fixed RK4 steps per second (at least)
  double force_noise_n = 0.0;            // σ of a white disturbance force per integration step
  std::uint64_t seed = 1;                // disturbance seed
};

void bind(io::ConfigSchema& schema, StageConfig& stage);

// Rules that involve more than one field: the integration rate must resolve the friction's
// stick slope (RK4 is stable for h·λ ≤ 2.78; required: h · coulomb/(mass·stick_velocity) ≤ 1).
Error validate(const StageConfig& stage);

}  // namespace kiloservo::sim
