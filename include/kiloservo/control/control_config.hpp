// SPDX-License-Identifier: MIT
// ControlConfig: the controllers and the loop's delays, section [control].
//
// Tuning is given as a loop shape, not as raw gains: the crossover frequency and three ratios
// place the PID's corners around it, and tune() (pid.hpp) turns that shape into per-axis gains
// from each axis's moving mass, so both axes get the same loop. loop_margins.hpp explains the
// default shape (30 Hz crossover against a one-frame delay) and computes its margins.
// The delays are those of the paper's set-up: the frame is read out and transferred after the
// exposure, detection, encoder, trajectory and controller take compute_delay_s, and only then is
// the new force applied (held until the next one).
#pragma once

#include "kiloservo/core/expected.hpp"
#include "kiloservo/io/config_schema.hpp"

namespace kiloservo::control {

struct ControlConfig {
  // Loop shape (both axes).
  double crossover_hz = 30.0;    // open-loop gain crossover
  double lead_ratio = 3.0;       // crossover / PD zero (kp/kd): phase lead atan(3) = 71.6°
  double integral_ratio = 10.0;  // crossover / integral corner (ki/kp)
  double filter_ratio = 8.0;     // derivative low-pass corner / crossover
  bool feedforward = true;       // m·a + c·v + Coulomb from the reference
  // Delays (s) from the frame's time stamp (mid-exposure) to the force.
  double readout_delay_s = 350e-6;  // end of exposure → image in memory (GigE transfer)
  double compute_delay_s = 400e-6;  // image in memory → force applied
  double design_delay_s = 1e-3;     // the delay the default tuning is proven against (one frame)
  // Stop-and-go (image-based).
  double step_acceleration_m_s2 = 8.0;  // peak acceleration of the quintic move between features
  double min_move_s = 0.005;            // shortest move
  double settle_tolerance_um = 0.5;  // image error (through the estimated scale) to count settled
  double dwell_s = 0.005;            // held settled this long before the next feature
  double max_step_s = 0.5;           // a step not settled by then is a fault
  double correct_after_s = 0.02;     // an error off the tolerance this long after a move: another
  double calibration_scale = 1.0;    // the controller's µm/px relative to the calibration's
  // Constant velocity.
  int horizon = 7;               // features planned through (the re-planner's horizon)
  double run_up_s = 0.05;        // quintic velocity ramp from rest to the set speed
  double stop_decel_m_s2 = 2.0;  // braking deceleration of a controlled stop
  // The plant model's own uncertainty: the largest force on an axis that the model (mass,
  // viscous and Coulomb friction) does not explain — cable drag, friction beyond the model,
  // cogging. Over that axis' mass it is the encoder's bound on the unexplained acceleration
  // across frames that did not come (EncoderConfig::model_error_um_s2, the aliasing guard). The
  // default is the default stage's Coulomb friction + 0.2 N: the whole friction model wrong, and
  // more. A stage that breaks the bound between two frames is caught as implausible motion.
  double model_error_n = 0.5;
};

void bind(io::ConfigSchema& schema, ControlConfig& control);
// Rules over more than one field: the force must be applied within the frame (half the exposure
// + read-out + compute < frame period), the derivative filter below Nyquist.
Error validate(const ControlConfig& control, double frame_period_s, double exposure_s);
// The delay from a frame's time stamp (mid-exposure) to its force.
[[nodiscard]] inline double sample_to_force_delay_s(const ControlConfig& c,
                                                    double exposure_s) noexcept {
  return 0.5 * exposure_s + c.readout_delay_s + c.compute_delay_s;
}

}  // namespace kiloservo::control
