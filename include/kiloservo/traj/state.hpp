// SPDX-License-Identifier: MIT
// State: one sample of a one-axis reference trajectory — position, velocity, acceleration, jerk.
//
// Units follow the caller's (µm and s in kiloservo's interfaces): q in µm, v in µm/s, a in µm/s²,
// j in µm/s³. Every trajectory of the module (polynomial, segments, re-planner) answers at(t_s)
// with one, noexcept and without allocating.
#pragma once

namespace kiloservo::traj {

struct State {
  double q = 0.0;  // position
  double v = 0.0;  // velocity
  double a = 0.0;  // acceleration
  double j = 0.0;  // jerk
};

}  // namespace kiloservo::traj
