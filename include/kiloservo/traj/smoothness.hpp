// SPDX-License-Identifier: MIT
// Smoothness metrics of a reference trajectory over a time span, and the velocity ripple over
// each feature.
//
// measure_smoothness() samples any trajectory with `State at(double) const` (polynomial,
// segments, re-planner) densely: peak and RMS acceleration, peak jerk, the integrated squared
// jerk ∫ j² dt (trapezoidal), and for each feature window — the time the camera is over that
// feature — the ripple max |v − v_desired| / |v_desired|. Steps of acceleration (two-point
// cubics) are not jerk samples; SegmentTrajectory::max_acceleration_step() reports those.
// Reporting only: it allocates.
#pragma once

#include <algorithm>
#include <cstddef>
#include <span>
#include <vector>

#include "kiloservo/traj/state.hpp"

namespace kiloservo::traj {

struct FeatureWindow {
  double t_begin_s = 0.0;
  double t_end_s = 0.0;
};

struct SmoothnessMetrics {
  double peak_acceleration = 0.0;        // max |a|
  double rms_acceleration = 0.0;         // sqrt(mean a²) over the span
  double peak_jerk = 0.0;                // max |j|
  double integrated_squared_jerk = 0.0;  // ∫ j² dt
  double peak_velocity_error = 0.0;      // max |v − v_desired| over the span
  std::vector<double> ripple;            // per window: max |v − v_desired| / |v_desired|
  double peak_ripple = 0.0;              // max over the windows
};

// From samples at equally spaced times t0 + i·dt (at least two).
SmoothnessMetrics smoothness_from_samples(std::span<const State> samples, double dt_s,
                                          double v_desired);

// Windows of half-width `half_width_s` centred on each crossing time.
std::vector<FeatureWindow> feature_windows(std::span<const double> crossing_times_s,
                                           double half_width_s);

template <typename Trajectory>
SmoothnessMetrics measure_smoothness(const Trajectory& trajectory, double t_begin_s, double t_end_s,
                                     double v_desired, std::span<const FeatureWindow> windows,
                                     std::size_t samples = 20001) {
  samples = std::max<std::size_t>(samples, 2);
  const double dt = (t_end_s - t_begin_s) / static_cast<double>(samples - 1);
  std::vector<State> states(samples);
  for (std::size_t i = 0; i < samples; ++i) {
    states[i] = trajectory.at(t_begin_s + dt * static_cast<double>(i));
  }
  SmoothnessMetrics m = smoothness_from_samples(states, dt, v_desired);
  constexpr int kWindowSamples = 400;
  for (const auto& w : windows) {
    double worst = 0.0;
    for (int i = 0; i <= kWindowSamples; ++i) {
      const double t = w.t_begin_s + (w.t_end_s - w.t_begin_s) * i / kWindowSamples;
      const double e = trajectory.at(t).v - v_desired;
      worst = std::max(worst, e < 0 ? -e : e);
    }
    const double r = worst / (v_desired < 0 ? -v_desired : v_desired);
    m.ripple.push_back(r);
    m.peak_ripple = std::max(m.peak_ripple, r);
  }
  return m;
}

}  // namespace kiloservo::traj
