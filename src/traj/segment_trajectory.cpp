// SPDX-License-Identifier: MIT
#include "kiloservo/traj/segment_trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "kiloservo/io/config_schema.hpp"

namespace kiloservo::traj {

namespace {

Error check_segments(std::span<const ViaPoint> points, const ViaPointSource& from, bool cubic) {
  Error errors;
  if (auto valid = validate_via_points(points, from, std::numeric_limits<std::size_t>::max());
      !valid) {
    errors.merge(valid.error());
  }
  const std::string prefix = from.source.empty() ? "" : std::string(from.source) + ": ";
  if (points.size() == 1) errors.add(prefix + "via points: segments need at least two points");
  if (points.size() > SegmentTrajectory::kMaxPoints) {
    errors.add(prefix + "via points: " + std::to_string(points.size()) +
               " points exceed the supported maximum of " +
               std::to_string(SegmentTrajectory::kMaxPoints) + " for segments");
  }
  for (std::size_t k = 0; k < points.size(); ++k) {
    if (!points[k].v) {
      errors.add(via_point_label(k, from) +
                 ": no velocity: the segment methods need a velocity at every point");
    }
    if (cubic && points[k].a) {
      errors.add(via_point_label(k, from) + ": acceleration " + io::format_number(*points[k].a) +
                 " given: two-point cubics cannot meet accelerations (use the quintic segments)");
    }
  }
  return errors;
}

}  // namespace

Expected<SegmentTrajectory> SegmentTrajectory::cubic(std::span<const ViaPoint> points,
                                                     const ViaPointSource& from) {
  if (Error errors = check_segments(points, from, true); !errors.empty()) return errors;
  SegmentTrajectory traj;
  traj.n_segments_ = points.size() - 1;
  traj.t_.resize(points.size());
  traj.c_.resize(traj.n_segments_);
  for (std::size_t k = 0; k < points.size(); ++k) traj.t_[k] = points[k].t_s;
  for (std::size_t k = 0; k < traj.n_segments_; ++k) {
    const double T = points[k + 1].t_s - points[k].t_s;
    const double d = points[k + 1].q - points[k].q;
    const double v0 = *points[k].v * T, v1 = *points[k + 1].v * T;
    traj.c_[k] = {points[k].q, v0, 3.0 * d - 2.0 * v0 - v1, -2.0 * d + v0 + v1, 0.0, 0.0};
  }
  return traj;
}

Expected<SegmentTrajectory> SegmentTrajectory::quintic(std::span<const ViaPoint> points,
                                                       const ViaPointSource& from) {
  if (Error errors = check_segments(points, from, false); !errors.empty()) return errors;
  const std::size_t n = points.size();
  const std::size_t segments = n - 1;
  std::vector<double> T(segments), ks(segments), ke(segments);
  for (std::size_t k = 0; k < segments; ++k) {
    T[k] = points[k + 1].t_s - points[k].t_s;
    const double d = points[k + 1].q - points[k].q;
    const double v0 = *points[k].v, v1 = *points[k + 1].v;
    // Jerk at the start and end of segment k, without the acceleration terms.
    ks[k] = (60.0 * d - 36.0 * v0 * T[k] - 24.0 * v1 * T[k]) / (T[k] * T[k] * T[k]);
    ke[k] = (60.0 * d - 24.0 * v0 * T[k] - 36.0 * v1 * T[k]) / (T[k] * T[k] * T[k]);
  }
  // Tridiagonal system lower[i]·a[i−1] + diag[i]·a[i] + upper[i]·a[i+1] = rhs[i].
  std::vector<double> lower(n, 0.0), diag(n, 0.0), upper(n, 0.0), rhs(n, 0.0), a(n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    if (points[i].a) {
      diag[i] = 1.0;
      rhs[i] = *points[i].a;
      continue;
    }
    if (i > 0) {  // jerk at the end of segment i−1: ke + (−3 a_{i−1} + 9 a_i)/T
      lower[i] += -3.0 / T[i - 1];
      diag[i] += 9.0 / T[i - 1];
      rhs[i] -= ke[i - 1];
    }
    if (i + 1 < n) {  // minus the jerk at the start of segment i: ks + (−9 a_i + 3 a_{i+1})/T
      diag[i] += 9.0 / T[i];
      upper[i] += -3.0 / T[i];
      rhs[i] += ks[i];
    }
  }
  // Thomas algorithm (the matrix is strictly diagonally dominant).
  for (std::size_t i = 1; i < n; ++i) {
    const double f = lower[i] / diag[i - 1];
    diag[i] -= f * upper[i - 1];
    rhs[i] -= f * rhs[i - 1];
  }
  for (std::size_t i = n; i-- > 0;) {
    a[i] = (rhs[i] - (i + 1 < n ? upper[i] * a[i + 1] : 0.0)) / diag[i];
  }
  SegmentTrajectory traj;
  traj.n_segments_ = segments;
  traj.t_.resize(n);
  traj.c_.resize(segments);
  for (std::size_t k = 0; k < n; ++k) traj.t_[k] = points[k].t_s;
  for (std::size_t k = 0; k < segments; ++k) {
    const double d = points[k + 1].q - points[k].q;
    const double V0 = *points[k].v * T[k], V1 = *points[k + 1].v * T[k];
    const double A0 = a[k] * T[k] * T[k], A1 = a[k + 1] * T[k] * T[k];
    traj.c_[k] = {points[k].q,
                  V0,
                  0.5 * A0,
                  0.5 * (20.0 * d - 8.0 * V1 - 12.0 * V0 - 3.0 * A0 + A1),
                  0.5 * (-30.0 * d + 14.0 * V1 + 16.0 * V0 + 3.0 * A0 - 2.0 * A1),
                  0.5 * (12.0 * d - 6.0 * V1 - 6.0 * V0 - A0 + A1)};
  }
  return traj;
}

State SegmentTrajectory::at_segment(std::size_t k, double t_s) const noexcept {
  const double T = t_[k + 1] - t_[k];
  const double w = 1.0 / T;
  const double u = (t_s - t_[k]) * w;
  const auto& c = c_[k];
  double p0 = c[5], p1 = 0.0, p2 = 0.0, p3 = 0.0;
  for (std::size_t i = 5; i-- > 0;) {
    p3 = p3 * u + 3.0 * p2;
    p2 = p2 * u + 2.0 * p1;
    p1 = p1 * u + p0;
    p0 = p0 * u + c[i];
  }
  return {p0, p1 * w, p2 * w * w, p3 * w * w * w};
}

State SegmentTrajectory::at(double t_s) const noexcept {
  // The segment whose start is the last breakpoint ≤ t (clamped to the first and last).
  const auto* begin = t_.data() + 1;
  const auto* end = t_.data() + n_segments_;
  const auto k = static_cast<std::size_t>(std::upper_bound(begin, end, t_s) - begin);
  return at_segment(k, t_s);
}

double SegmentTrajectory::max_acceleration_step() const noexcept {
  double step = 0.0;
  for (std::size_t k = 1; k < n_segments_; ++k) {
    step = std::max(step, std::abs(at_segment(k, t_[k]).a - at_segment(k - 1, t_[k]).a));
  }
  return step;
}

}  // namespace kiloservo::traj
