// SPDX-License-Identifier: MIT
// StageConfig: the xy-table's two linear-motor axes (DESIGN.md's default plant), section [stage].
#pragma once

#include "kiloservo/core/expected.hpp"
#include "kiloservo/io/config_schema.hpp"

namespace kiloservo::sim {

struct AxisConfig {
  double mass_kg = 1.0;
  double viscous_n_s_per_m = 5.0;
  double coulomb_n = 0.3;
  double force_limit_n = 40.0;
};

struct StageConfig {
  AxisConfig x{2.0, 5.0, 0.3, 40.0};
  AxisConfig y{1.0, 5.0, 0.3, 40.0};
};

void bind(io::ConfigSchema& schema, StageConfig& stage);

}  // namespace kiloservo::sim
