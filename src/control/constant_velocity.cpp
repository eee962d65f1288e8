// SPDX-License-Identifier: MIT
#include "kiloservo/control/constant_velocity.hpp"

#include <algorithm>
#include <cmath>

namespace kiloservo::control {

const char* to_string(ConstantVelocityStatus status) noexcept {
  switch (status) {
    case ConstantVelocityStatus::kRunUp:
      return "run-up";
    case ConstantVelocityStatus::kTracking:
      return "tracking";
    case ConstantVelocityStatus::kReplanned:
      return "replanned";
    case ConstantVelocityStatus::kRejected:
      return "replan-rejected";
    case ConstantVelocityStatus::kBeyondPlan:
      return "beyond-plan";
    case ConstantVelocityStatus::kNonFinite:
      return "non-finite";
  }
  return "unknown";
}

Expected<ConstantVelocity> ConstantVelocity::create(const ConstantVelocityConfig& config) {
  Error errors;
  auto num = io::format_number;
  if (!std::isfinite(config.v_desired_um_s) || config.v_desired_um_s == 0.0) {
    errors.add("constant velocity: v_desired_um_s = " + num(config.v_desired_um_s) +
               ": must be finite and non-zero");
  }
  if (!(config.feedforward_lead_s >= 0.0) || !(config.feedforward_lead_s < 1.0)) {
    errors.add("constant velocity: feedforward_lead_s = " + num(config.feedforward_lead_s) +
               ": must be in [0, 1)");
  }
  if (!(config.run_up_s > 0.0)) {
    errors.add("constant velocity: run_up_s = " + num(config.run_up_s) + ": must be positive");
  }
  const auto cap = std::min<std::size_t>(kMaxFeatures, traj::max_horizon(false));
  if (config.horizon < 1 || static_cast<std::size_t>(config.horizon) > cap) {
    errors.add("constant velocity: horizon = " + std::to_string(config.horizon) +
               ": must be in [1, " + std::to_string(cap) + "]");
  }
  if (!errors.empty()) return errors;
  traj::ReplannerConfig rc;
  rc.horizon = static_cast<std::size_t>(config.horizon);
  rc.v_desired_um_s = config.v_desired_um_s;
  auto planner = traj::Replanner::create(rc);
  if (!planner) return planner.error();
  return ConstantVelocity(config, std::move(planner.value()));
}

void ConstantVelocity::fit_row(std::span<const RowFeature> row) noexcept {
  std::size_t n = 0;
  double sx = 0.0, sy = 0.0;
  for (const auto& f : row) {
    if (!std::isfinite(f.x_um) || !std::isfinite(f.y_um)) continue;
    sx += f.x_um;
    sy += f.y_um;
    ++n;
  }
  if (n == 0) return;
  const double mx = sx / static_cast<double>(n), my = sy / static_cast<double>(n);
  double sxx = 0.0, sxy = 0.0;
  for (const auto& f : row) {
    if (!std::isfinite(f.x_um) || !std::isfinite(f.y_um)) continue;
    sxx += (f.x_um - mx) * (f.x_um - mx);
    sxy += (f.x_um - mx) * (f.y_um - my);
  }
  line_x0_ = mx;
  line_y0_ = my;
  line_slope_ = (n >= 2 && sxx > 0.0) ? sxy / sxx : 0.0;
  have_line_ = true;
}

traj::State ConstantVelocity::y_on_line(const traj::State& x) const noexcept {
  return {line_y0_ + line_slope_ * (x.q - line_x0_), line_slope_ * x.v, line_slope_ * x.a,
          line_slope_ * x.j};
}

void ConstantVelocity::start(double t_s, Vec2 position_um,
                             std::span<const RowFeature> row) noexcept {
  run_up_ = true;
  have_plan_ = false;
  have_line_ = false;
  t0_s_ = t_s;
  start_um_ = position_um;
  line_y0_ = position_um.y;
  line_x0_ = position_um.x;
  line_slope_ = 0.0;
  fit_row(row);
  ref_x_ = ff_x_ = {position_um.x, 0.0, 0.0, 0.0};
  ref_y_ = ff_y_ = {position_um.y, 0.0, 0.0, 0.0};
}

ConstantVelocityStatus ConstantVelocity::replan(double t_s,
                                                std::span<const RowFeature> ahead) noexcept {
  // Features strictly ahead of the reference along the travel, nearest first.
  const double dir = config_.v_desired_um_s > 0.0 ? 1.0 : -1.0;
  const double lead_um = std::abs(config_.v_desired_um_s) * 2e-3;  // at least 2 ms ahead
  std::size_t n = 0;
  for (const auto& f : ahead) {
    if (!std::isfinite(f.x_um)) continue;
    if ((f.x_um - ref_x_.q) * dir <= lead_um) continue;
    if (n < buffer_.size()) buffer_[n++] = f.x_um;
  }
  std::sort(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(n),
            [dir](double a, double b) { return a * dir < b * dir; });
  if (n == 0) return ConstantVelocityStatus::kTracking;
  const traj::State now = ref_x_;
  const auto status = planner_.replan(t_s, now, {buffer_.data(), n});
  if (status != traj::ReplanStatus::kOk) {
    ++rejected_;
    return ConstantVelocityStatus::kRejected;
  }
  have_plan_ = true;
  // Re-fit y's line through the same features. The new line is moved 80 % of the way back to
  // the current reference: y_ref stays (nearly) continuous — a full jump would be the noise of
  // the measured positions, felt as a force step — and still converges onto the row within a
  // few re-plans.
  const double old_y = ref_y_.q;
  fit_row(ahead);
  line_y0_ += 0.8 * (old_y - y_on_line(now).q);
  return ConstantVelocityStatus::kReplanned;
}

void ConstantVelocity::ramp(double t_s, traj::State& x, traj::State& y) const noexcept {
  const double v = config_.v_desired_um_s;
  const double T = config_.run_up_s;
  const double tau = std::clamp((t_s - t0_s_) / T, 0.0, 1.0);
  const double t2 = tau * tau, t3 = t2 * tau;
  // Velocity v·s(τ); position its integral v·T·(2.5τ⁴ − 3τ⁵ + τ⁶); past the end, on at v.
  const double s = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
  const double ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2);
  const double dds = 60.0 * tau - 180.0 * t2 + 120.0 * t3;
  const double S = t2 * t2 * (2.5 - 3.0 * tau + t2);
  const double late_s = std::max(0.0, t_s - t0_s_ - T);
  x = {start_um_.x + v * T * S + v * late_s, v * s, v * ds / T, v * dds / (T * T)};
  // y blends from its start onto the row's line: y = y₀ + (line(x) − y₀)·s(τ).
  const traj::State line = y_on_line(x);
  const double gap = line.q - start_um_.y;
  y = {start_um_.y + gap * s, gap * ds / T + s * line.v,
       gap * dds / (T * T) + 2.0 * ds / T * line.v + s * line.a, 0.0};
}

ConstantVelocityStatus ConstantVelocity::step(double t_s, std::span<const RowFeature> ahead,
                                              bool new_feature) noexcept {
  if (!std::isfinite(t_s)) return ConstantVelocityStatus::kNonFinite;
  const double lead = config_.feedforward_lead_s;
  if (run_up_) {
    if (!have_line_) fit_row(ahead);
    ramp(t_s, ref_x_, ref_y_);
    ramp(t_s + lead, ff_x_, ff_y_);
    if (t_s < t0_s_ + config_.run_up_s - 1e-9) return ConstantVelocityStatus::kRunUp;
    run_up_ = false;
    planner_.reset(t_s, {ref_x_.q, config_.v_desired_um_s, 0.0, 0.0});
    ref_x_ = planner_.at(t_s);
    ref_y_ = y_on_line(ref_x_);
    const auto status = replan(t_s, ahead);
    ff_x_ = planner_.at(t_s + lead);
    ff_y_ = y_on_line(ff_x_);
    return status;
  }
  ConstantVelocityStatus status = ConstantVelocityStatus::kTracking;
  ref_x_ = planner_.at(t_s);
  ref_y_ = y_on_line(ref_x_);
  if (new_feature) status = replan(t_s, ahead);
  ff_x_ = planner_.at(t_s + lead);
  ff_y_ = y_on_line(ff_x_);
  if (have_plan_ && t_s > planner_.trajectory().t_end_s()) {
    return ConstantVelocityStatus::kBeyondPlan;
  }
  return status;
}

}  // namespace kiloservo::control
