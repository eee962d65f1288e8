// SPDX-License-Identifier: MIT
// Replanner: receding-horizon re-planning for constant-velocity tracking over a feature row.
//
// At the frame where a new feature enters the view, the loop calls replan() with the reference
// state now (q, v, a at t_now — take it from the current plan, so the switch is seamless) and the
// positions of the next features ahead. The new plan is the one polynomial that starts from that
// state (position, velocity and acceleration: the switch is continuous in all three) and crosses
// each of the next N features at the desired velocity, feature k at the time constant-velocity
// motion from here would reach it: t_k = t_now + (x_k − q_now) / v_desired. Optionally the
// acceleration at each feature is held at zero too (the paper's Figure 5 shows why that is not
// the default). With that timing and a current state at v_desired with zero acceleration, the
// plan is exactly the constant-velocity line: spacing errors shift the crossing times, not the
// velocity. A fixed schedule (crossing times given) turns them into velocity ripple instead.
//
// Usage:  auto planner = Replanner::create(config).value();   // set-up: validates, may allocate
//         planner.reset(t0, {q0, v0, 0.0});
//         every frame:  if (new_feature) planner.replan(t, planner.at(t), features_ahead_um);
//                       const State ref = planner.at(t);
// Real-time contract: replan() and at() are noexcept and allocate nothing; replan() returns a
// status, and a rejected input leaves the previous plan in force (counted in rejected()).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/traj/polynomial_trajectory.hpp"
#include "kiloservo/traj/state.hpp"

namespace kiloservo::traj {

struct ReplannerConfig {
  std::size_t horizon = 7;          // features planned through (the paper: 7 ahead + now)
  double v_desired_um_s = 20000.0;  // crossing velocity; its sign is the direction of travel
  bool zero_acceleration_at_features = false;
  double min_lead_s = 1e-4;  // the first feature must be at least this far ahead
};

// The largest horizon the fixed capacity allows for the given acceleration setting.
[[nodiscard]] std::size_t max_horizon(bool zero_acceleration_at_features) noexcept;

enum class ReplanStatus : std::uint8_t {
  kOk,
  kNoFeatures,     // an empty list
  kNonFinite,      // a NaN or infinite state, time or feature position
  kFeatureBehind,  // the first feature is not ahead (in time) by min_lead_s
  kNotMonotonic,   // the features (or given times) are not strictly ordered along the travel
  kTimesMismatch,  // fewer crossing times than features to plan through
  kSolveFailed,    // the polynomial could not be formed (does not happen for valid input)
};

[[nodiscard]] const char* to_string(ReplanStatus status) noexcept;

class Replanner {
 public:
  static Expected<Replanner> create(const ReplannerConfig& config);

  // Starts from a state with no features planned (a Taylor polynomial of the state).
  void reset(double t_s, const State& state) noexcept;
  // Plans through the first min(horizon, size) of `features_um` (nearest first), crossing each
  // at the time constant-velocity motion from `now` would reach it.
  ReplanStatus replan(double t_now_s, const State& now,
                      std::span<const double> features_um) noexcept;
  // The same with the crossing times given (a fixed schedule, as in the paper's figures, where
  // feature k is crossed at t = k s whatever its position): as many times as features used.
  ReplanStatus replan(double t_now_s, const State& now, std::span<const double> features_um,
                      std::span<const double> crossing_times_s) noexcept;

  [[nodiscard]] State at(double t_s) const noexcept { return trajectory_.at(t_s); }
  [[nodiscard]] const PolynomialTrajectory& trajectory() const noexcept { return trajectory_; }
  [[nodiscard]] const ReplannerConfig& config() const noexcept { return config_; }
  [[nodiscard]] std::uint64_t replans() const noexcept { return replans_; }
  [[nodiscard]] std::uint64_t rejected() const noexcept { return rejected_; }
  [[nodiscard]] ReplanStatus last_status() const noexcept { return last_status_; }

 private:
  explicit Replanner(const ReplannerConfig& config) noexcept : config_(config) {}
  ReplanStatus plan(double t_now_s, const State& now, std::span<const double> features_um,
                    const double* crossing_times_s) noexcept;
  ReplannerConfig config_;
  PolynomialTrajectory trajectory_;
  std::array<ViaPoint, kMaxConstraints> points_{};
  std::uint64_t replans_ = 0;
  std::uint64_t rejected_ = 0;
  ReplanStatus last_status_ = ReplanStatus::kOk;
};

}  // namespace kiloservo::traj
