// SPDX-License-Identifier: MIT
#include "kiloservo/traj/smoothness.hpp"

#include <cmath>

namespace kiloservo::traj {

SmoothnessMetrics smoothness_from_samples(std::span<const State> samples, double dt_s,
                                          double v_desired) {
  SmoothnessMetrics m;
  if (samples.size() < 2) return m;
  double sum_a2 = 0.0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const State& s = samples[i];
    m.peak_acceleration = std::max(m.peak_acceleration, std::abs(s.a));
    m.peak_jerk = std::max(m.peak_jerk, std::abs(s.j));
    m.peak_velocity_error = std::max(m.peak_velocity_error, std::abs(s.v - v_desired));
    const double w = (i == 0 || i + 1 == samples.size()) ? 0.5 : 1.0;  // trapezoid weights
    sum_a2 += w * s.a * s.a;
    m.integrated_squared_jerk += w * s.j * s.j * dt_s;
  }
  const double span = dt_s * static_cast<double>(samples.size() - 1);
  m.rms_acceleration = std::sqrt(sum_a2 * dt_s / span);
  return m;
}

std::vector<FeatureWindow> feature_windows(std::span<const double> crossing_times_s,
                                           double half_width_s) {
  std::vector<FeatureWindow> windows;
  for (double t : crossing_times_s) windows.push_back({t - half_width_s, t + half_width_s});
  return windows;
}

}  // namespace kiloservo::traj
