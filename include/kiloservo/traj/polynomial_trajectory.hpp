// SPDX-License-Identifier: MIT
// PolynomialTrajectory: the one polynomial through all via points and derivative constraints.
//
// The paper (section 4) solves the confluent Vandermonde system a = T⁻¹q for raw-time monomial
// coefficients; at degree 15 that matrix has a condition number near 1e17 (far worse when the
// times lie near 1000 s), so the coefficients are noise. Here, instead:
//   * time is re-centred and scaled, s = (t − t_mid) / half_span, so every node lies in [−1, 1];
//   * the polynomial is held in Newton form over confluent (Hermite) nodes, the nodes ordered
//     Leja-fashion (each next point farthest, in product of distances, from those before), and
//     its coefficients are the confluent divided differences — never monomial coefficients;
//   * q, v, a and jerk at any time come from one nested (Horner-like) pass over that form:
//     O(degree), noexcept, no allocation.
// An acceleration given without the velocity at the same point is not Hermite data (it is
// Birkhoff interpolation, which can be singular): such conditions are met by a small dense solve
// on top of the Hermite part, and a singular or numerically singular one is an error naming the
// point — never a wild polynomial.
//
// Real-time contract: the object is a fixed-size value (std::array storage, degree ≤ 63);
// solve() and at() allocate nothing and throw nothing, and solve() changes the object only when
// it succeeds, so a bad input never corrupts the last good trajectory. create() is the set-up
// gate that allocates its messages.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/traj/state.hpp"
#include "kiloservo/traj/via_point.hpp"

namespace kiloservo::traj {

enum class SolveStatus : std::uint8_t {
  kOk,
  kNoPoints,            // an empty list
  kNonFinite,           // a NaN or infinite time, position, velocity or acceleration
  kTimesNotIncreasing,  // t_k ≤ t_{k−1}
  kTooManyConstraints,  // more than kMaxConstraints conditions
  kSingular,            // the derivative conditions do not determine one polynomial
  kIllConditioned,      // they do, but only with an amplification above kMaxAmplification
};

struct SolveResult {
  SolveStatus status = SolveStatus::kOk;
  std::size_t point = 0;       // the offending point (for the per-point statuses)
  double amplification = 1.0;  // of the Birkhoff part (1 when every condition is Hermite)
  [[nodiscard]] bool ok() const noexcept { return status == SolveStatus::kOk; }
};

[[nodiscard]] const char* to_string(SolveStatus status) noexcept;

class PolynomialTrajectory {
 public:
  // Above this, the Birkhoff (gap) conditions are rejected as numerically singular.
  static constexpr double kMaxAmplification = 1e10;

  // A constant trajectory at 0 (degree 0), valid for any time.
  PolynomialTrajectory() noexcept;

  // Set-up: validates (all violations, one line each) and solves.
  static Expected<PolynomialTrajectory> create(std::span<const ViaPoint> points,
                                               const ViaPointSource& from = {});

  // Real-time: solves for `points`; on failure the object keeps its previous trajectory.
  SolveResult solve(std::span<const ViaPoint> points) noexcept;

  [[nodiscard]] State at(double t_s) const noexcept;
  // Position only (a shorter pass).
  [[nodiscard]] double position(double t_s) const noexcept;

  [[nodiscard]] std::size_t degree() const noexcept { return count_ - 1; }
  [[nodiscard]] double t_begin_s() const noexcept { return t_begin_s_; }
  [[nodiscard]] double t_end_s() const noexcept { return t_end_s_; }
  // The Newton form in scaled time (for tests and the curious): nodes and coefficients.
  [[nodiscard]] std::span<const double> nodes() const noexcept { return {nodes_.data(), count_}; }
  [[nodiscard]] std::span<const double> coefficients() const noexcept {
    return {coefficients_.data(), count_};
  }
  [[nodiscard]] double t_mid_s() const noexcept { return t_mid_s_; }
  [[nodiscard]] double half_span_s() const noexcept { return half_span_s_; }

 private:
  std::array<double, kMaxConstraints> nodes_{};         // s-values, Leja-ordered groups
  std::array<double, kMaxConstraints> coefficients_{};  // divided differences
  std::size_t count_ = 1;
  double t_mid_s_ = 0.0;
  double half_span_s_ = 1.0;
  double inv_half_span_ = 1.0;
  double t_begin_s_ = 0.0;
  double t_end_s_ = 0.0;
};

}  // namespace kiloservo::traj
