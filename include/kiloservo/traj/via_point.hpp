// SPDX-License-Identifier: MIT
// ViaPoint: a time and position the trajectory must pass, with optional velocity and acceleration.
//
// A via point always fixes the position; a velocity or acceleration left empty is free. The
// polynomial through points 0..n with m derivative constraints has degree n + m (8 points with
// 8 velocities: degree 15). validate_via_points() is the one gate for outside input: it reports
// every violation, one line each, naming the point, the value and the rule:
//   via point 3: time 2 is not after time 2 of point 2
// It allocates (messages); the real-time solvers repeat the same checks without messages.
#pragma once

#include <cstddef>
#include <optional>
#include <span>
#include <string_view>

#include "kiloservo/core/expected.hpp"

namespace kiloservo::traj {

// Capacity of the single polynomial and the re-planner (fixed, so the per-frame path never
// allocates): at most kMaxConstraints conditions (positions + velocities + accelerations), i.e.
// degree ≤ kMaxDegree.
inline constexpr std::size_t kMaxConstraints = 64;
inline constexpr std::size_t kMaxDegree = kMaxConstraints - 1;

struct ViaPoint {
  double t_s = 0.0;           // time
  double q = 0.0;             // position (µm)
  std::optional<double> v{};  // velocity (µm/s), empty: free
  std::optional<double> a{};  // acceleration (µm/s²), empty: free
};

// Number of conditions the points impose (each position, velocity and acceleration given).
[[nodiscard]] std::size_t count_constraints(std::span<const ViaPoint> points) noexcept;

// Where the points came from, for messages: `source` prefixes each ("points.csv:"), and
// `lines[k]`, when given, is the input line of point k ("points.csv:5: via point 3: ...").
struct ViaPointSource {
  std::string_view source{};
  std::span<const std::size_t> lines{};
};

// Checks what every method needs: at least one point, finite values and strictly increasing
// times; and at most `max_conditions` conditions (the single polynomial's kMaxConstraints; the
// piecewise methods have no such limit). Singularity is the solver's to find (it depends on the
// method); PolynomialTrajectory::create() reports it in the same style.
Expected<void> validate_via_points(std::span<const ViaPoint> points,
                                   const ViaPointSource& from = {},
                                   std::size_t max_conditions = kMaxConstraints);

// The message prefix for point k: "[source:][line: ]via point k".
[[nodiscard]] std::string via_point_label(std::size_t k, const ViaPointSource& from);

}  // namespace kiloservo::traj
