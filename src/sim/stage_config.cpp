// SPDX-License-Identifier: MIT
#include "kiloservo/sim/stage_config.hpp"

#include <string>

namespace kiloservo::sim {

void bind(io::ConfigSchema& s, StageConfig& stage) {
  using io::Bounds;
  for (auto [name, axis] : {std::pair{"x", &stage.x}, std::pair{"y", &stage.y}}) {
    const std::string p = std::string("stage.") + name + "_";
    s.add(p + "mass_kg", &axis->mass_kg, Bounds{0, 1e4, true}, "moving mass, kg");
    s.add(p + "viscous_n_s_per_m", &axis->viscous_n_s_per_m, Bounds{0, 1e6},
          "viscous friction, N s/m");
    s.add(p + "coulomb_n", &axis->coulomb_n, Bounds{0, 1e4}, "Coulomb friction, N");
    s.add(p + "force_limit_n", &axis->force_limit_n, Bounds{0, 1e5, true}, "motor force limit, N");
  }
}

}  // namespace kiloservo::sim
