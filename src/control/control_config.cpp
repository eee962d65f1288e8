// SPDX-License-Identifier: MIT
#include "kiloservo/control/control_config.hpp"

#include <string>

namespace kiloservo::control {

void bind(io::ConfigSchema& s, ControlConfig& c) {
  using io::Bounds;
  s.add("control.crossover_hz", &c.crossover_hz, Bounds{0.1, 200}, "open-loop gain crossover, Hz");
  s.add("control.lead_ratio", &c.lead_ratio, Bounds{1, 20}, "crossover / PD zero");
  s.add("control.integral_ratio", &c.integral_ratio, Bounds{2, 1000},
        "crossover / integral corner");
  s.add("control.filter_ratio", &c.filter_ratio, Bounds{1, 100},
        "derivative low-pass corner / crossover");
  s.add("control.feedforward", &c.feedforward, "model feed-forward m a + c v + Coulomb");
  s.add("control.readout_delay_s", &c.readout_delay_s, Bounds{0, 0.1},
        "end of exposure to image in memory, s");
  s.add("control.compute_delay_s", &c.compute_delay_s, Bounds{0, 0.1},
        "image in memory to force applied, s");
  s.add("control.design_delay_s", &c.design_delay_s, Bounds{0, 0.1},
        "delay the tuning is checked against, s");
  s.add("control.step_acceleration_m_s2", &c.step_acceleration_m_s2, Bounds{0.01, 1000, true},
        "stop-and-go: peak acceleration of a move, m/s^2");
  s.add("control.min_move_s", &c.min_move_s, Bounds{0.001, 10}, "stop-and-go: shortest move, s");
  s.add("control.settle_tolerance_um", &c.settle_tolerance_um, Bounds{0, 1000, true},
        "stop-and-go: settled within this image error, µm");
  s.add("control.dwell_s", &c.dwell_s, Bounds{0, 10}, "stop-and-go: held settled this long, s");
  s.add("control.max_step_s", &c.max_step_s, Bounds{0.01, 100},
        "stop-and-go: a step not settled by then is a fault, s");
  s.add("control.correct_after_s", &c.correct_after_s, Bounds{0.001, 100},
        "stop-and-go: an error beyond the tolerance this long after a move is a new move, s");
  s.add("control.calibration_scale", &c.calibration_scale, Bounds{0.5, 2},
        "controller's µm/px relative to the calibration (robustness studies)");
  s.add("control.horizon", &c.horizon, Bounds{1, 20},
        "constant velocity: features planned through");
  s.add("control.run_up_s", &c.run_up_s, Bounds{0.001, 10},
        "constant velocity: ramp from rest to the set speed, s");
  s.add("control.stop_decel_m_s2", &c.stop_decel_m_s2, Bounds{0.01, 1000, true},
        "controlled stop: braking deceleration, m/s^2");
  s.add("control.model_error_n", &c.model_error_n, Bounds{0, 1e5},
        "largest force the plant model does not explain, N (the encoder's guard across lost "
        "frames)");
}

Error validate(const ControlConfig& c, double frame_period_s, double exposure_s) {
  Error errors;
  auto num = io::format_number;
  if (0.5 * exposure_s + c.readout_delay_s + c.compute_delay_s >= frame_period_s) {
    errors.add("control.compute_delay_s = " + num(c.compute_delay_s) +
               ": with control.readout_delay_s = " + num(c.readout_delay_s) +
               " and half the exposure (" + num(0.5 * exposure_s) +
               " s) must end within one frame period (" + num(frame_period_s) + " s)");
  }
  if (c.crossover_hz * c.filter_ratio >= 0.5 / frame_period_s) {
    errors.add("control.filter_ratio = " + num(c.filter_ratio) +
               ": the derivative filter (crossover_hz × filter_ratio = " +
               num(c.crossover_hz * c.filter_ratio) + " Hz) must be below the Nyquist frequency (" +
               num(0.5 / frame_period_s) + " Hz)");
  }
  return errors;
}

}  // namespace kiloservo::control
