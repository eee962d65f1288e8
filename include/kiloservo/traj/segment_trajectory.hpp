// SPDX-License-Identifier: MIT
// SegmentTrajectory: piecewise polynomials between consecutive via points, for comparison with
// the single polynomial.
//
//   * cubic(): two-point cubics meeting position and velocity at both ends (the paper's Figure 4
//     alternative). Continuous in q and v; the acceleration steps at every interior point whose
//     velocity is given. Free velocities are chosen to minimise the integrated squared
//     acceleration (a cubic spline: the acceleration is continuous there, zero at a free end).
//   * quintic(): two-point quintics meeting position, velocity and acceleration at both ends.
//     Given velocities and accelerations are met; free ones are chosen to minimise the integrated
//     squared jerk, which makes the jerk continuous where the acceleration is free and the snap
//     where the velocity is (a free end gets zero jerk or snap): one block tridiagonal solve,
//     symmetric positive definite. Continuous in q, v and a. Two points with nothing given
//     leave it undetermined (every parabola through them has no jerk): refused.
// Each segment is held as a quintic (or cubic) in the local time
// u = (t − t_k)/(t_{k+1} − t_k) ∈ [0, 1], where monomials are well conditioned.
// Any number of points up to kMaxPoints (the segments are allocated by cubic() and quintic(), at
// set-up). Real-time contract: at() is noexcept and allocates nothing.
#pragma once

#include <array>
#include <cstddef>
#include <span>
#include <vector>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/traj/state.hpp"
#include "kiloservo/traj/via_point.hpp"

namespace kiloservo::traj {

class SegmentTrajectory {
 public:
  static constexpr std::size_t kMaxPoints = 1'000'000;

  static Expected<SegmentTrajectory> cubic(std::span<const ViaPoint> points,
                                           const ViaPointSource& from = {});
  static Expected<SegmentTrajectory> quintic(std::span<const ViaPoint> points,
                                             const ViaPointSource& from = {});

  // Outside [t_begin, t_end] the first or last segment is extended.
  [[nodiscard]] State at(double t_s) const noexcept;

  [[nodiscard]] std::size_t segments() const noexcept { return n_segments_; }
  [[nodiscard]] double t_begin_s() const noexcept { return t_[0]; }
  [[nodiscard]] double t_end_s() const noexcept { return t_[n_segments_]; }
  // The largest step |a(t_k⁺) − a(t_k⁻)| at an interior point (0 for quintics, up to rounding).
  [[nodiscard]] double max_acceleration_step() const noexcept;

 private:
  SegmentTrajectory() = default;
  [[nodiscard]] State at_segment(std::size_t k, double t_s) const noexcept;
  std::vector<double> t_;                 // breakpoints
  std::vector<std::array<double, 6>> c_;  // coefficients in u, lowest first
  std::size_t n_segments_ = 0;
};

}  // namespace kiloservo::traj
