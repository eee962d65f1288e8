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
    s.add(p + "stick_velocity_um_s", &axis->stick_velocity_um_s, Bounds{0.01, 1e5},
          "Coulomb friction smoothed as coulomb_n tanh(v / this), µm/s");
    s.add(p + "cogging_n", &axis->cogging_n, Bounds{0, 1e3}, "cogging ripple amplitude, N");
    s.add(p + "cogging_period_um", &axis->cogging_period_um, Bounds{1, 1e6},
          "cogging ripple period, µm");
    s.add(p + "cogging_phase_deg", &axis->cogging_phase_deg, Bounds{-360, 360},
          "cogging ripple phase at x = 0, degrees");
  }
  s.add("stage.coupling", &stage.coupling, Bounds{-0.5, 0.5},
        "fraction of each motor's force acting on the other axis");
  s.add("stage.integration_rate_hz", &stage.integration_rate_hz, Bounds{1000, 1e7},
        "plant RK4 steps per second (at least)");
  s.add("stage.force_noise_n", &stage.force_noise_n, Bounds{0, 100},
        "sigma of a white disturbance force per integration step, N");
  s.add("stage.seed", &stage.seed, "disturbance seed");
}

Error validate(const StageConfig& stage) {
  Error errors;
  for (auto [name, axis] : {std::pair{"x", &stage.x}, std::pair{"y", &stage.y}}) {
    // The friction's steepest slope, coulomb / stick velocity, sets the plant's fastest pole.
    const double lambda =
        (axis->coulomb_n / (axis->stick_velocity_um_s * 1e-6) + axis->viscous_n_s_per_m) /
        axis->mass_kg;
    if (lambda > stage.integration_rate_hz) {
      errors.add("stage.integration_rate_hz = " + io::format_number(stage.integration_rate_hz) +
                 ": must be at least " + io::format_number(lambda) + " for axis " + name +
                 " (its friction slope (coulomb_n / stick_velocity + viscous) / mass; raise "
                 "stick_velocity_um_s or the rate)");
    }
  }
  return errors;
}

}  // namespace kiloservo::sim
