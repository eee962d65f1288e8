// SPDX-License-Identifier: MIT
#include "kiloservo/traj/polynomial_trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "kiloservo/io/config_schema.hpp"

namespace kiloservo::traj {

const char* to_string(SolveStatus status) noexcept {
  switch (status) {
    case SolveStatus::kOk:
      return "ok";
    case SolveStatus::kNoPoints:
      return "no points";
    case SolveStatus::kNonFinite:
      return "non-finite value";
    case SolveStatus::kTimesNotIncreasing:
      return "times not increasing";
    case SolveStatus::kTooManyConstraints:
      return "too many constraints";
    case SolveStatus::kSingular:
      return "singular";
    case SolveStatus::kIllConditioned:
      return "ill-conditioned";
  }
  return "unknown";
}

PolynomialTrajectory::PolynomialTrajectory() noexcept = default;

namespace {

constexpr std::size_t kN = kMaxConstraints;

bool finite(const ViaPoint& p) noexcept {
  return std::isfinite(p.t_s) && std::isfinite(p.q) && (!p.v || std::isfinite(*p.v)) &&
         (!p.a || std::isfinite(*p.a));
}

// Value and first two derivatives of the Newton basis products π_m(s) = Π_{l<m} (s − z_l),
// accumulated up to m = count; returns π''_m for m in [first, count) through `out`.
void basis_second_derivatives(const double* z, std::size_t first, std::size_t count, double s,
                              double* out) noexcept {
  double p0 = 1.0, p1 = 0.0, p2 = 0.0;
  for (std::size_t m = 0; m < count; ++m) {
    if (m >= first) out[m - first] = p2;
    const double d = s - z[m];
    p2 = p2 * d + 2.0 * p1;
    p1 = p1 * d + p0;
    p0 = p0 * d;
  }
}

// Second derivative (in s) of the Newton form with `count` coefficients.
double newton_second_derivative(const double* z, const double* c, std::size_t count,
                                double s) noexcept {
  double p0 = c[count - 1], p1 = 0.0, p2 = 0.0;
  for (std::size_t k = count - 1; k-- > 0;) {
    const double d = s - z[k];
    p2 = p2 * d + 2.0 * p1;
    p1 = p1 * d + p0;
    p0 = p0 * d + c[k];
  }
  return p2;
}

// Leja order of the points: each next one maximises the product of its distances to those
// already taken (with their multiplicities); the running products are renormalised each step.
// The first is the point farthest from the middle.
void leja_order(const std::array<double, kN>& s_point,
                const std::array<std::uint8_t, kN>& multiplicity, std::size_t n_points,
                std::array<std::uint8_t, kN>& order) noexcept {
  std::array<double, kN> score{};
  std::array<bool, kN> taken{};
  std::size_t first = 0;
  for (std::size_t k = 1; k < n_points; ++k) {
    if (std::abs(s_point[k]) > std::abs(s_point[first])) first = k;
  }
  for (std::size_t k = 0; k < n_points; ++k) score[k] = 1.0;
  std::size_t chosen = first;
  for (std::size_t r = 0; r < n_points; ++r) {
    order[r] = static_cast<std::uint8_t>(chosen);
    taken[chosen] = true;
    if (r + 1 == n_points) break;
    double best = -1.0;
    std::size_t next = 0;
    for (std::size_t k = 0; k < n_points; ++k) {
      if (taken[k]) continue;
      const double d = std::abs(s_point[k] - s_point[chosen]);
      double f = d;
      for (std::uint8_t m = 1; m < multiplicity[chosen]; ++m) f *= d;
      score[k] *= f;
      if (score[k] > best) {
        best = score[k];
        next = k;
      }
    }
    if (best > 0.0) {
      const double inv_best = 1.0 / best;
      for (std::size_t k = 0; k < n_points; ++k) score[k] *= inv_best;
    }
    chosen = next;
  }
}

// Solves the n × n system m x = rhs in place (row-major; Gaussian elimination with partial
// pivoting, the identity carried along into `inv`): m is left diagonal, rhs its right-hand side
// and inv with it, so that M⁻¹ = diag⁻¹ · inv. False at a pivot below 64 ε (the entries are ≤ 1);
// `failed_col`: its column.
bool eliminate(std::array<double, kN * kN>& m, std::array<double, kN * kN>& inv,
               std::array<double, kN>& rhs, std::size_t n, std::size_t& failed_col) noexcept {
  constexpr double kTiny = 64.0 * std::numeric_limits<double>::epsilon();
  for (std::size_t col = 0; col < n; ++col) {
    std::size_t pivot = col;
    for (std::size_t r = col + 1; r < n; ++r) {
      if (std::abs(m[r * n + col]) > std::abs(m[pivot * n + col])) pivot = r;
    }
    if (!(std::abs(m[pivot * n + col]) > kTiny)) {
      failed_col = col;
      return false;
    }
    if (pivot != col) {
      for (std::size_t x = 0; x < n; ++x) {
        std::swap(m[pivot * n + x], m[col * n + x]);
        std::swap(inv[pivot * n + x], inv[col * n + x]);
      }
      std::swap(rhs[pivot], rhs[col]);
    }
    const double inv_pivot = 1.0 / m[col * n + col];
    for (std::size_t r = 0; r < n; ++r) {
      if (r == col) continue;
      const double f = m[r * n + col] * inv_pivot;
      if (f == 0.0) continue;
      for (std::size_t x = 0; x < n; ++x) {
        m[r * n + x] -= f * m[col * n + x];
        inv[r * n + x] -= f * inv[col * n + x];
      }
      rhs[r] -= f * rhs[col];
    }
  }
  return true;
}

// Accelerations without velocities (Birkhoff conditions): extra Newton terms, one per such
// point, whose coefficients come from a small dense solve. The extra terms vanish with their
// first derivative at every Hermite node, so the Hermite part is untouched. Appends the extra
// nodes to z and their coefficients to c after the n_hermite Hermite ones; the result carries
// the amplification ‖M⁻¹‖₁ of the solve in natural units, or why it failed.
SolveResult birkhoff_terms(std::span<const ViaPoint> points, const std::array<double, kN>& s_point,
                           double half, std::size_t n_hermite, std::size_t n_gaps,
                           std::array<double, kN>& z, std::array<double, kN>& c) noexcept {
  const std::size_t n_points = points.size();
  std::array<std::uint8_t, kN> gap_point{};
  std::size_t g = 0;
  for (std::size_t k = 0; k < n_points; ++k) {
    if (!points[k].v && points[k].a) {
      gap_point[g] = static_cast<std::uint8_t>(k);
      z[n_hermite + g] = s_point[k];
      ++g;
    }
  }
  const std::size_t count = n_hermite + n_gaps;
  // Natural size of each extra term's second derivative: its largest magnitude over the
  // point times and the interval ends. The matrix in those units has entries ≤ 1.
  std::array<double, kN> scale{};
  std::array<double, kN> row{};
  auto widen = [&](double s) {
    basis_second_derivatives(z.data(), n_hermite, count, s, row.data());
    for (std::size_t col = 0; col < n_gaps; ++col)
      scale[col] = std::max(scale[col], std::abs(row[col]));
  };
  for (std::size_t k = 0; k < n_points; ++k) widen(s_point[k]);
  widen(-1.0);
  widen(1.0);
  // m: n_gaps × n_gaps, row-major; rhs beside it; inv: the identity, for ‖M⁻¹‖₁.
  std::array<double, kN * kN> m{};
  std::array<double, kN * kN> inv{};
  std::array<double, kN> rhs{};
  for (std::size_t r = 0; r < n_gaps; ++r) {
    const ViaPoint& p = points[gap_point[r]];
    const double s = s_point[gap_point[r]];
    basis_second_derivatives(z.data(), n_hermite, count, s, row.data());
    for (std::size_t col = 0; col < n_gaps; ++col) {
      m[r * n_gaps + col] = scale[col] > 0.0 ? row[col] / scale[col] : 0.0;
      inv[r * n_gaps + col] = r == col ? 1.0 : 0.0;
    }
    rhs[r] = *p.a * half * half - newton_second_derivative(z.data(), c.data(), n_hermite, s);
  }
  std::size_t failed_col = 0;
  if (!eliminate(m, inv, rhs, n_gaps, failed_col)) {
    return {SolveStatus::kSingular, gap_point[failed_col], std::numeric_limits<double>::infinity()};
  }
  double amplification = 0.0;
  for (std::size_t col = 0; col < n_gaps; ++col) {
    double sum = 0.0;
    for (std::size_t r = 0; r < n_gaps; ++r)
      sum += std::abs(inv[r * n_gaps + col] / m[r * n_gaps + r]);
    amplification = std::max(amplification, sum);
  }
  if (!(amplification <= PolynomialTrajectory::kMaxAmplification)) {
    // Name the point whose condition is weakest: the largest row of M⁻¹.
    std::size_t worst = 0;
    double worst_sum = -1.0;
    for (std::size_t r = 0; r < n_gaps; ++r) {
      double sum = 0.0;
      for (std::size_t x = 0; x < n_gaps; ++x) sum += std::abs(inv[r * n_gaps + x]);
      sum /= std::abs(m[r * n_gaps + r]);
      if (sum > worst_sum) {
        worst_sum = sum;
        worst = r;
      }
    }
    const bool singular = !(amplification < 1.0 / std::numeric_limits<double>::epsilon());
    return {singular ? SolveStatus::kSingular : SolveStatus::kIllConditioned, gap_point[worst],
            amplification};
  }
  for (std::size_t col = 0; col < n_gaps; ++col) {
    c[n_hermite + col] = rhs[col] / m[col * n_gaps + col] / scale[col];
  }
  return {SolveStatus::kOk, 0, amplification};
}

}  // namespace

SolveResult PolynomialTrajectory::solve(std::span<const ViaPoint> points) noexcept {
  const std::size_t n_points = points.size();
  if (n_points == 0) return {SolveStatus::kNoPoints, 0, 1.0};
  std::size_t conditions = 0;
  for (std::size_t k = 0; k < n_points; ++k) {
    if (!finite(points[k])) return {SolveStatus::kNonFinite, k, 1.0};
    if (k > 0 && !(points[k].t_s > points[k - 1].t_s)) {
      return {SolveStatus::kTimesNotIncreasing, k, 1.0};
    }
    conditions += 1 + (points[k].v ? 1U : 0U) + (points[k].a ? 1U : 0U);
    if (conditions > kN) return {SolveStatus::kTooManyConstraints, k, 1.0};
  }
  const double t0 = points.front().t_s;
  const double t1 = points.back().t_s;
  const double t_mid = n_points == 1 ? t0 : 0.5 * t0 + 0.5 * t1;
  const double half = n_points == 1 ? 1.0 : 0.5 * (t1 - t0);
  if (!std::isfinite(half) || !(half > 0.0)) return {SolveStatus::kNonFinite, n_points - 1, 1.0};
  const double inv_half = 1.0 / half;

  // Scaled times and the Hermite multiplicity of each point (1: q; 2: q, v; 3: q, v, a).
  std::array<double, kN> s_point{};
  std::array<std::uint8_t, kN> multiplicity{};
  std::size_t n_gaps = 0;
  for (std::size_t k = 0; k < n_points; ++k) {
    s_point[k] = (points[k].t_s - t_mid) * inv_half;
    const bool has_v = points[k].v.has_value();
    multiplicity[k] =
        static_cast<std::uint8_t>(1 + (has_v ? 1 : 0) + (has_v && points[k].a ? 1 : 0));
    if (!has_v && points[k].a) ++n_gaps;
  }

  std::array<std::uint8_t, kN> order{};
  leja_order(s_point, multiplicity, n_points, order);

  // Confluent nodes, grouped by point, and the scaled derivative data f^(j)/j! of each point.
  std::array<double, kN> z{};
  std::array<double, kN> c{};
  std::array<std::uint8_t, kN> group{};
  std::size_t n_hermite = 0;
  for (std::size_t r = 0; r < n_points; ++r) {
    const std::size_t k = order[r];
    for (std::uint8_t m = 0; m < multiplicity[k]; ++m) {
      z[n_hermite] = s_point[k];
      group[n_hermite] = static_cast<std::uint8_t>(k);
      c[n_hermite] = points[k].q;
      ++n_hermite;
    }
  }
  // Divided differences in place: column j overwrites c[i] for i ≥ j, bottom up.
  for (std::size_t j = 1; j < n_hermite; ++j) {
    for (std::size_t i = n_hermite - 1; i >= j; --i) {
      if (group[i] == group[i - j]) {
        const ViaPoint& p = points[group[i]];
        c[i] = j == 1 ? *p.v * half : 0.5 * *p.a * half * half;
      } else {
        c[i] = (c[i] - c[i - 1]) / (z[i] - z[i - j]);
      }
    }
  }

  std::size_t count = n_hermite;
  double amplification = 1.0;
  if (n_gaps > 0) {
    const SolveResult extra = birkhoff_terms(points, s_point, half, n_hermite, n_gaps, z, c);
    if (extra.status != SolveStatus::kOk) return extra;
    count = n_hermite + n_gaps;
    amplification = extra.amplification;
  }

  for (std::size_t i = 0; i < count; ++i) {
    if (!std::isfinite(c[i]))
      return {SolveStatus::kIllConditioned, group[std::min(i, n_hermite - 1)], amplification};
  }
  // Accept: only now is the object changed.
  nodes_ = z;
  coefficients_ = c;
  count_ = count;
  t_mid_s_ = t_mid;
  half_span_s_ = half;
  inv_half_span_ = inv_half;
  t_begin_s_ = t0;
  t_end_s_ = t1;
  return {SolveStatus::kOk, 0, amplification};
}

State PolynomialTrajectory::at(double t_s) const noexcept {
  const double s = (t_s - t_mid_s_) * inv_half_span_;
  const double* z = nodes_.data();
  const double* c = coefficients_.data();
  double p0 = c[count_ - 1], p1 = 0.0, p2 = 0.0, p3 = 0.0;
  for (std::size_t k = count_ - 1; k-- > 0;) {
    const double d = s - z[k];
    p3 = p3 * d + 3.0 * p2;
    p2 = p2 * d + 2.0 * p1;
    p1 = p1 * d + p0;
    p0 = p0 * d + c[k];
  }
  const double w = inv_half_span_;
  return {p0, p1 * w, p2 * w * w, p3 * w * w * w};
}

double PolynomialTrajectory::position(double t_s) const noexcept {
  const double s = (t_s - t_mid_s_) * inv_half_span_;
  double p0 = coefficients_[count_ - 1];
  for (std::size_t k = count_ - 1; k-- > 0;) p0 = p0 * (s - nodes_[k]) + coefficients_[k];
  return p0;
}

Expected<PolynomialTrajectory> PolynomialTrajectory::create(std::span<const ViaPoint> points,
                                                            const ViaPointSource& from) {
  if (auto valid = validate_via_points(points, from); !valid) return valid.error();
  PolynomialTrajectory trajectory;
  const SolveResult result = trajectory.solve(points);
  if (result.ok()) return trajectory;
  const std::string label = via_point_label(result.point, from);
  switch (result.status) {
    case SolveStatus::kSingular:
      return Error(label + ": acceleration " +
                   io::format_number(points[result.point].a.value_or(0.0)) +
                   " without a velocity at this point makes the system singular: no unique "
                   "polynomial meets it (give the velocity too, or leave the acceleration free)");
    case SolveStatus::kIllConditioned:
      return Error(label + ": acceleration " +
                   io::format_number(points[result.point].a.value_or(0.0)) +
                   " without a velocity at this point makes the system numerically singular "
                   "(amplification " +
                   io::format_number(result.amplification) + " exceeds " +
                   io::format_number(kMaxAmplification) +
                   "; give the velocity too, or leave the acceleration free)");
    default:
      return Error(label + ": " + to_string(result.status));  // validation covers the rest
  }
}

}  // namespace kiloservo::traj
