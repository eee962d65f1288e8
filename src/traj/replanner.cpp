// SPDX-License-Identifier: MIT
#include "kiloservo/traj/replanner.hpp"

#include <cmath>
#include <string>

#include "kiloservo/io/config_schema.hpp"

namespace kiloservo::traj {

std::size_t max_horizon(bool zero_acceleration_at_features) noexcept {
  // The start contributes 3 conditions, each feature 2 (or 3 with the acceleration).
  return (kMaxConstraints - 3) / (zero_acceleration_at_features ? 3 : 2);
}

const char* to_string(ReplanStatus status) noexcept {
  switch (status) {
    case ReplanStatus::kOk:
      return "ok";
    case ReplanStatus::kNoFeatures:
      return "no features";
    case ReplanStatus::kNonFinite:
      return "non-finite input";
    case ReplanStatus::kFeatureBehind:
      return "first feature not ahead";
    case ReplanStatus::kNotMonotonic:
      return "features not ordered along the travel";
    case ReplanStatus::kTimesMismatch:
      return "fewer crossing times than features";
    case ReplanStatus::kSolveFailed:
      return "solve failed";
  }
  return "unknown";
}

Expected<Replanner> Replanner::create(const ReplannerConfig& config) {
  Error errors;
  const std::size_t max = max_horizon(config.zero_acceleration_at_features);
  if (config.horizon < 1 || config.horizon > max) {
    errors.add("replanner: horizon " + std::to_string(config.horizon) + " must be in [1, " +
               std::to_string(max) + "] (capacity " + std::to_string(kMaxConstraints) +
               " conditions" +
               (config.zero_acceleration_at_features ? ", 3 per feature)" : ", 2 per feature)"));
  }
  if (!std::isfinite(config.v_desired_um_s) || config.v_desired_um_s == 0.0) {
    errors.add("replanner: v_desired_um_s = " + io::format_number(config.v_desired_um_s) +
               ": must be finite and non-zero");
  }
  if (!std::isfinite(config.min_lead_s) || config.min_lead_s < 0.0) {
    errors.add("replanner: min_lead_s = " + io::format_number(config.min_lead_s) +
               ": must be finite and >= 0");
  }
  if (!errors.empty()) return errors;
  return Replanner(config);
}

void Replanner::reset(double t_s, const State& state) noexcept {
  const ViaPoint start{t_s, state.q, state.v, state.a};
  if (trajectory_.solve(std::span(&start, 1)).ok()) {
    last_status_ = ReplanStatus::kOk;
  } else {
    last_status_ = ReplanStatus::kNonFinite;
    ++rejected_;
  }
}

ReplanStatus Replanner::replan(double t_now_s, const State& now,
                               std::span<const double> features_um) noexcept {
  return plan(t_now_s, now, features_um, nullptr);
}

ReplanStatus Replanner::replan(double t_now_s, const State& now,
                               std::span<const double> features_um,
                               std::span<const double> crossing_times_s) noexcept {
  const std::size_t n = features_um.size() < config_.horizon ? features_um.size() : config_.horizon;
  if (crossing_times_s.size() < n) {
    ++rejected_;
    last_status_ = ReplanStatus::kTimesMismatch;
    return last_status_;
  }
  return plan(t_now_s, now, features_um, crossing_times_s.data());
}

ReplanStatus Replanner::plan(double t_now_s, const State& now, std::span<const double> features_um,
                             const double* crossing_times_s) noexcept {
  auto reject = [this](ReplanStatus status) {
    ++rejected_;
    last_status_ = status;
    return status;
  };
  if (features_um.empty()) return reject(ReplanStatus::kNoFeatures);
  if (!std::isfinite(t_now_s) || !std::isfinite(now.q) || !std::isfinite(now.v) ||
      !std::isfinite(now.a)) {
    return reject(ReplanStatus::kNonFinite);
  }
  const std::size_t n = features_um.size() < config_.horizon ? features_um.size() : config_.horizon;
  const double v = config_.v_desired_um_s;
  const double inv_v = 1.0 / v;
  points_[0] = {t_now_s, now.q, now.v, now.a};
  double t_previous = t_now_s;
  for (std::size_t k = 0; k < n; ++k) {
    const double x = features_um[k];
    const double t =
        crossing_times_s != nullptr ? crossing_times_s[k] : t_now_s + (x - now.q) * inv_v;
    if (!std::isfinite(x) || !std::isfinite(t)) return reject(ReplanStatus::kNonFinite);
    if (k > 0 && !((x - features_um[k - 1]) * v > 0.0)) return reject(ReplanStatus::kNotMonotonic);
    if (k == 0 && !(t >= t_now_s + config_.min_lead_s && t > t_now_s)) {
      return reject(ReplanStatus::kFeatureBehind);
    }
    if (k > 0 && !(t > t_previous)) return reject(ReplanStatus::kNotMonotonic);
    points_[k + 1] = {t, x, v, std::nullopt};
    if (config_.zero_acceleration_at_features) points_[k + 1].a = 0.0;
    t_previous = t;
  }
  if (!trajectory_.solve(std::span(points_.data(), n + 1)).ok()) {
    return reject(ReplanStatus::kSolveFailed);
  }
  ++replans_;
  last_status_ = ReplanStatus::kOk;
  return ReplanStatus::kOk;
}

}  // namespace kiloservo::traj
