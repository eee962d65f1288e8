// SPDX-License-Identifier: MIT
#include "kiloservo/traj/via_point.hpp"

#include <cmath>
#include <string>

#include "kiloservo/io/config_schema.hpp"

namespace kiloservo::traj {

std::size_t count_constraints(std::span<const ViaPoint> points) noexcept {
  std::size_t count = 0;
  for (const auto& p : points) {
    count += 1 + (p.v ? 1U : 0U) + (p.a ? 1U : 0U);
  }
  return count;
}

namespace {

std::string prefix(const ViaPointSource& from) {
  return from.source.empty() ? std::string{} : std::string(from.source) + ": ";
}

}  // namespace

std::string via_point_label(std::size_t k, const ViaPointSource& from) {
  std::string label(from.source);
  if (k < from.lines.size()) {
    label += (label.empty() ? "line " : ":") + std::to_string(from.lines[k]);
  }
  if (!label.empty()) label += ": ";
  return label + "via point " + std::to_string(k);
}

Expected<void> validate_via_points(std::span<const ViaPoint> points, const ViaPointSource& from,
                                   std::size_t max_conditions) {
  Error errors;
  if (points.empty()) {
    errors.add(prefix(from) + "via points: none given: at least one is needed");
    return errors;
  }
  auto check_finite = [&](std::size_t k, const char* what, double value) {
    if (!std::isfinite(value)) {
      errors.add(via_point_label(k, from) + ": " + what + " " + io::format_number(value) +
                 " is not finite");
    }
  };
  for (std::size_t k = 0; k < points.size(); ++k) {
    const auto& p = points[k];
    check_finite(k, "time", p.t_s);
    check_finite(k, "position", p.q);
    if (p.v) check_finite(k, "velocity", *p.v);
    if (p.a) check_finite(k, "acceleration", *p.a);
    if (k > 0 && std::isfinite(p.t_s) && std::isfinite(points[k - 1].t_s) &&
        !(p.t_s > points[k - 1].t_s)) {
      errors.add(via_point_label(k, from) + ": time " + io::format_number(p.t_s) +
                 " is not after time " + io::format_number(points[k - 1].t_s) + " of point " +
                 std::to_string(k - 1));
    }
  }
  if (points.size() > 1 && std::isfinite(points.front().t_s) && std::isfinite(points.back().t_s) &&
      !std::isfinite(points.back().t_s - points.front().t_s)) {
    errors.add(prefix(from) + "via points: the time span " + io::format_number(points.front().t_s) +
               " to " + io::format_number(points.back().t_s) + " overflows a double");
  }
  const std::size_t conditions = count_constraints(points);
  if (conditions > max_conditions) {
    errors.add(prefix(from) + "via points: " + std::to_string(conditions) +
               " conditions (positions, velocities and accelerations) exceed the single "
               "polynomial's maximum of " +
               std::to_string(max_conditions) + " (degree " + std::to_string(max_conditions - 1) +
               "; the piecewise methods, segments and quintic, take any number)");
  }
  return to_expected(std::move(errors));
}

}  // namespace kiloservo::traj
