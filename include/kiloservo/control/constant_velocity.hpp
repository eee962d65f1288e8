// SPDX-License-Identifier: MIT
// ConstantVelocity: the reference for crossing every feature of a row at the set speed.
//
// The paper's second mode (the inkjet case). From rest, a run-up: the velocity rises from 0 to
// v_desired by the quintic 10τ³ − 15τ⁴ + 6τ⁵ over run_up_s (rest-to-speed with zero acceleration
// at both ends). From then on x follows traj::Replanner: at every frame where a new feature is
// given (the loop says so), the polynomial is re-planned from the current reference state through
// the next features (up to the horizon) so each is crossed at v_desired — the features' measured
// stage positions, so placement errors shift crossing times, not velocities.
// The other axis follows the row: y_ref = y₀ + slope·(x_ref − x̄), the line through the same
// features' y (least squares; slope 0 from a single feature), with v_y = slope·v_x and
// a_y = slope·a_x; during the run-up y blends from its start to that line by the same quintic.
//
// Features are given in stage coordinates: a feature's x_um, y_um is where the stage must be for
// the camera's centre to be over it (the loop computes them from the encoder's position and the
// calibration). Past the last planned feature the polynomial would extrapolate, so a step beyond
// the plan's end is reported (kBeyondPlan: the loop must stop).
//
// Real-time contract: create() validates; start() and step() are noexcept and allocate nothing.
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "kiloservo/control/control_config.hpp"
#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/vec2.hpp"
#include "kiloservo/traj/replanner.hpp"
#include "kiloservo/traj/state.hpp"

namespace kiloservo::control {

struct ConstantVelocityConfig {
  double v_desired_um_s = 20000.0;  // along stage x; its sign is the direction
  int horizon = 7;
  double run_up_s = 0.05;
  // The feed-forward is taken this much later than the reference: the force computed now acts
  // from the sample-to-force delay on, for one frame, so it should be the one the reference
  // needs then (delay + half a frame).
  double feedforward_lead_s = 0.0;
};

struct RowFeature {
  double x_um = 0.0;
  double y_um = 0.0;
};

enum class ConstantVelocityStatus : std::uint8_t {
  kRunUp,
  kTracking,
  kReplanned,   // a new plan this frame
  kRejected,    // a re-plan was rejected (the previous plan stays; counted)
  kBeyondPlan,  // past the last planned feature (fault)
  kNonFinite,   // a NaN time (fault)
};

[[nodiscard]] const char* to_string(ConstantVelocityStatus status) noexcept;

class ConstantVelocity {
 public:
  static constexpr std::size_t kMaxFeatures = 20;
  static Expected<ConstantVelocity> create(const ConstantVelocityConfig& config);

  // At rest at `position_um`: the run-up begins at t_s — pass the time the first force acts
  // (the frame's time + the sample-to-force delay), so that the ramp's start has force behind
  // it; `row` (may be empty) sets y's line.
  void start(double t_s, Vec2 position_um, std::span<const RowFeature> row) noexcept;
  // One frame: `ahead` are the row's features (any order; those not ahead of the reference are
  // ignored), `new_feature` whether one entered the view this frame.
  ConstantVelocityStatus step(double t_s, std::span<const RowFeature> ahead,
                              bool new_feature) noexcept;

  [[nodiscard]] const traj::State& reference_x() const noexcept { return ref_x_; }
  [[nodiscard]] const traj::State& reference_y() const noexcept { return ref_y_; }
  // The reference at t + feedforward_lead_s: its v and a are the feed-forward's.
  [[nodiscard]] const traj::State& feedforward_x() const noexcept { return ff_x_; }
  [[nodiscard]] const traj::State& feedforward_y() const noexcept { return ff_y_; }
  [[nodiscard]] bool running_up() const noexcept { return run_up_; }
  [[nodiscard]] const traj::Replanner& planner() const noexcept { return planner_; }
  [[nodiscard]] std::uint64_t rejected() const noexcept { return rejected_; }
  [[nodiscard]] const ConstantVelocityConfig& config() const noexcept { return config_; }

 private:
  ConstantVelocity(const ConstantVelocityConfig& config, traj::Replanner planner) noexcept
      : config_(config), planner_(std::move(planner)) {}
  void fit_row(std::span<const RowFeature> row) noexcept;
  ConstantVelocityStatus replan(double t_s, std::span<const RowFeature> ahead) noexcept;
  traj::State y_on_line(const traj::State& x) const noexcept;
  void ramp(double t_s, traj::State& x, traj::State& y) const noexcept;

  ConstantVelocityConfig config_;
  traj::Replanner planner_;
  std::array<double, kMaxFeatures> buffer_{};
  bool run_up_ = true;
  bool have_plan_ = false;
  double t0_s_ = 0.0;
  Vec2 start_um_;
  double line_y0_ = 0.0, line_x0_ = 0.0, line_slope_ = 0.0;
  bool have_line_ = false;
  traj::State ref_x_, ref_y_, ff_x_, ff_y_;
  std::uint64_t rejected_ = 0;
};

}  // namespace kiloservo::control
