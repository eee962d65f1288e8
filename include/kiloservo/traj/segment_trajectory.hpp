// SPDX-License-Identifier: MIT
// SegmentTrajectory: piecewise polynomials between consecutive via points, for comparison with
// the single polynomial.
//
//   * cubic(): two-point cubics meeting position and velocity at both ends (the paper's Figure 4
//     alternative). Continuous in q and v; the acceleration steps at every interior point.
//   * quintic(): two-point quintics meeting position, velocity and acceleration at both ends.
//     Accelerations that are given are met; free ones are chosen so that the jerk is continuous
//     too (which minimises the integrated squared jerk; a free end gets zero jerk), by one
//     tridiagonal solve. Continuous in q, v and a.
// Every point needs a velocity. Each segment is held as a quintic (or cubic) in the local time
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
