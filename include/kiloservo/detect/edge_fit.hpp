// SPDX-License-Identifier: MIT
// Robust straight-line fits to the sub-pixel points of one feature edge, and their crossings.
//
// An edge is t = c0 + c1·(s - s_ref): s runs along the edge (x for the top and bottom edges, y for
// the left and right ones) and t across it. The fit is least squares, then points farther than
// max(k·1.4826·MAD, tolerance) from the line are rejected and the line refitted, twice: dust,
// scratches and defects on an edge move a few points far, not the line. The median is selected
// only when some point could fail the gate (a counting pass proves otherwise for a clean edge),
// and the sums are taken relative to the first point in vector lanes: the result is that of the
// plain two-pass definition to ~1e-13 px (tests/detect/edge_fit_test.cpp checks it).
//
// Real-time contract: noexcept, no allocation (the caller passes the scratch span).
#pragma once

#include <cstdint>
#include <span>

#include "kiloservo/core/vec2.hpp"

namespace kiloservo::detect {

struct EdgeLine {
  double c0 = 0.0;      // t at s_ref
  double c1 = 0.0;      // dt/ds
  double s_ref = 0.0;   // mean s of the inliers
  double rms_px = 0.0;  // inliers' residual
  int points = 0;
  int inliers = 0;
  [[nodiscard]] bool valid() const noexcept { return inliers >= 2; }
  [[nodiscard]] double at(double s) const noexcept { return c0 + c1 * (s - s_ref); }
};

struct EdgeFitOptions {
  double reject_sigmas = 3.5;      // outlier gate in robust standard deviations
  double min_tolerance_px = 0.05;  // never reject closer than this
};

// The sums of a least-squares pass over all the points, relative to a point (s0, t0) near them:
// n, Σ(s - s0), Σ(s - s0)², Σ(t - t0), Σ(s - s0)(t - t0).
struct LineSums {
  double n = 0.0, s = 0.0, ss = 0.0, t = 0.0, st = 0.0;
  double s0 = 0.0, t0 = 0.0;
};

// `inlier` receives 1 for kept points; `scratch` holds at least s.size() doubles. `all_sums`, if
// given, are the sums of every point (the caller took them while computing t): the first pass.
EdgeLine fit_edge_line(std::span<const double> s, std::span<const double> t,
                       std::span<std::uint8_t> inlier, std::span<double> scratch,
                       const EdgeFitOptions& options = {},
                       const LineSums* all_sums = nullptr) noexcept;

// The crossing of a horizontal-ish edge y = h(x) and a vertical-ish edge x = v(y).
inline Vec2 intersect(const EdgeLine& h, const EdgeLine& v) noexcept {
  // y = h.c0 + h.c1 (x - h.s_ref),  x = v.c0 + v.c1 (y - v.s_ref)
  const double x = (v.c0 + v.c1 * (h.c0 - h.c1 * h.s_ref - v.s_ref)) / (1.0 - h.c1 * v.c1);
  return {x, h.at(x)};
}

}  // namespace kiloservo::detect
