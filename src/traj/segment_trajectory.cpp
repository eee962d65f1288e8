// SPDX-License-Identifier: MIT
#include "kiloservo/traj/segment_trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "kiloservo/io/config_schema.hpp"

namespace kiloservo::traj {

namespace {

// "[source: ]via points", for a message about all the points.
std::string points_label(const ViaPointSource& from) {
  return (from.source.empty() ? std::string() : std::string(from.source) + ": ") + "via points";
}

Error check_segments(std::span<const ViaPoint> points, const ViaPointSource& from, bool cubic) {
  Error errors;
  if (auto valid = validate_via_points(points, from, std::numeric_limits<std::size_t>::max());
      !valid) {
    errors.merge(valid.error());
  }
  const std::string prefix = points_label(from);
  if (points.size() == 1) errors.add(prefix + ": segments need at least two points");
  if (points.size() > SegmentTrajectory::kMaxPoints) {
    errors.add(prefix + ": " + std::to_string(points.size()) +
               " points exceed the supported maximum of " +
               std::to_string(SegmentTrajectory::kMaxPoints) + " for segments");
  }
  for (std::size_t k = 0; k < points.size(); ++k) {
    if (cubic && points[k].a) {
      errors.add(via_point_label(k, from) + ": acceleration " + io::format_number(*points[k].a) +
                 " given: two-point cubics cannot meet accelerations (use the quintic segments)");
    }
  }
  if (!cubic && points.size() == 2 && !points[0].v && !points[0].a && !points[1].v &&
      !points[1].a) {
    errors.add(prefix +
               ": two points without a velocity or an acceleration: the least-jerk "
               "quintic is not determined (any parabola through them has no jerk): give one");
  }
  return errors;
}

// The free derivatives at the points: velocities (cubic, order m = 2) or velocities and
// accelerations (quintic, m = 3), chosen to minimise Σ ∫ (q⁽ᵐ⁾)² dt over the segments — the
// integrated squared acceleration or jerk — with the given ones held. Its normal equations are
// symmetric positive definite and block tridiagonal (m − 1 unknowns a point); they are scaled to
// a unit diagonal and solved by block Cholesky. The optimum makes q⁽²ᵐ⁻²⁾ and q⁽²ᵐ⁻³⁾
// continuous where their derivative is free (a quintic's snap where the velocity is free, its
// jerk where the acceleration is); a free end gets q⁽²ᵐ⁻²⁾ or q⁽²ᵐ⁻³⁾ zero.
//
// On segment k of length T, in u = (t − t_k)/T, the order-m coefficients are linear in the end
// derivatives: c = P·x + d·Δq with x = (v0, a0, v1, a1) (cubic: (v0, v1)), and
// ∫ (q⁽ᵐ⁾)² dt = T^(1−2m) · cᵀ·G·c with G the Gram matrix of the monomials' m-th derivatives on
// [0, 1]. Returns false if the system is singular (check_segments() refuses the one case).
// A segment of length T: its order-m coefficients' rows (cubic c2, c3; quintic c3, c4, c5) over
// the end derivatives x, over Δq, and their Gram matrix.
struct OrderRows {
  std::size_t count;
  double p[3][4];
  double dq[3];
  double g[3][3];
};
OrderRows order_rows(bool quintic, double T) {
  if (quintic) {
    const double T2 = T * T;
    return {3,
            {{-6.0 * T, -1.5 * T2, -4.0 * T, 0.5 * T2},
             {8.0 * T, 1.5 * T2, 7.0 * T, -T2},
             {-3.0 * T, -0.5 * T2, -3.0 * T, 0.5 * T2}},
            {10.0, -15.0, 6.0},
            {{36, 72, 120}, {72, 192, 360}, {120, 360, 720}}};
  }
  return {2, {{-2.0 * T, -T}, {T, T}}, {3.0, -2.0}, {{4, 6}, {6, 12}}};
}

bool free_derivatives(std::span<const ViaPoint> points, bool quintic, std::vector<double>& v,
                      std::vector<double>& a) {
  const std::size_t n = points.size();
  const std::size_t r = quintic ? 2 : 1;  // unknowns a point: v (and a)
  const std::size_t l = 2 * r;            // a segment's: both ends'
  v.assign(n, 0.0);
  a.assign(n, 0.0);
  // H (n·r square, block tridiagonal) and b of H·x = b, as diagonal blocks D[i] and the blocks
  // L[i] = H(i, i − 1), r × r each, row-major.
  std::vector<double> D(n * r * r, 0.0), L(n * r * r, 0.0), b(n * r, 0.0);
  const auto block = [&](std::size_t i, std::size_t k) -> double* {  // H(i, k), |i − k| ≤ 1
    return i == k ? &D[i * r * r] : &L[std::max(i, k) * r * r];
  };
  const auto h = [&](std::size_t row, std::size_t col) -> double& {
    const std::size_t i = row / r, k = col / r;
    // L[i] holds H(i, i − 1); H(i − 1, i) is its transpose.
    if (k + 1 == i || i == k) return block(i, k)[(row % r) * r + col % r];
    return block(i, k)[(col % r) * r + row % r];
  };
  for (std::size_t k = 0; k + 1 < n; ++k) {
    const double T = points[k + 1].t_s - points[k].t_s;
    const double dq = points[k + 1].q - points[k].q;
    const OrderRows o = order_rows(quintic, T);
    const auto& P = o.p;
    const auto& G = o.g;
    const auto& dp = o.dq;
    const std::size_t rows = o.count;
    const double w = std::pow(T, 1.0 - 2.0 * (quintic ? 3.0 : 2.0));
    // H += w·PᵀGP, b −= w·PᵀG·d·Δq over the segment's unknowns k·r .. k·r + l − 1.
    for (std::size_t i = 0; i < l; ++i) {
      double gd = 0.0;
      for (std::size_t s1 = 0; s1 < rows; ++s1) {
        for (std::size_t s2 = 0; s2 < rows; ++s2) gd += P[s1][i] * G[s1][s2] * dp[s2];
      }
      b[k * r + i] -= w * gd * dq;
      for (std::size_t j = 0; j <= i; ++j) {
        double e = 0.0;
        for (std::size_t s1 = 0; s1 < rows; ++s1) {
          for (std::size_t s2 = 0; s2 < rows; ++s2) e += P[s1][i] * G[s1][s2] * P[s2][j];
        }
        h(k * r + i, k * r + j) += w * e;
        if (j != i && (k * r + i) / r == (k * r + j) / r) h(k * r + j, k * r + i) += w * e;
      }
    }
  }
  // The given derivatives: their rows and columns become the identity, their columns' terms move
  // to the other rows' right-hand sides.
  const auto given = [&](std::size_t g) -> std::optional<double> {
    const ViaPoint& p = points[g / r];
    return g % r == 0 ? p.v : p.a;
  };
  const std::size_t m = n * r;
  for (std::size_t g = 0; g < m; ++g) {
    const auto value = given(g);
    if (!value) continue;
    const std::size_t lo = g / r == 0 ? 0 : (g / r - 1) * r;
    const std::size_t hi = std::min(m, (g / r + 2) * r);
    for (std::size_t o = lo; o < hi; ++o) {
      if (o == g) continue;
      double& e = h(o, g);
      b[o] -= e * *value;
      e = 0.0;
      if (o / r != g / r) continue;  // the transpose is the same entry off the diagonal block
      h(g, o) = 0.0;
    }
    h(g, g) = 1.0;
    b[g] = *value;
  }
  // Unit diagonal: x = S·y, S = diag(1/√H_gg).
  std::vector<double> scale(m);
  for (std::size_t g = 0; g < m; ++g) {
    if (!(h(g, g) > 0.0)) return false;
    scale[g] = 1.0 / std::sqrt(h(g, g));
  }
  for (std::size_t g = 0; g < m; ++g) {
    const std::size_t lo = g / r == 0 ? 0 : (g / r - 1) * r;
    for (std::size_t o = lo; o <= g; ++o) {
      h(g, o) *= scale[g] * scale[o];
      if (o / r == g / r && o != g) h(o, g) *= scale[g] * scale[o];
    }
    b[g] *= scale[g];
  }
  // Block Cholesky as block LDLᵀ elimination: D'[i] = D[i] − L[i]·D'[i−1]⁻¹·L[i]ᵀ.
  const auto inverse = [r](const double* B, double* out) {
    if (r == 1) {
      if (!(B[0] > 1e-13)) return false;
      out[0] = 1.0 / B[0];
      return true;
    }
    const double det = B[0] * B[3] - B[1] * B[2];
    if (!(B[0] > 1e-13 && det > 1e-13)) return false;
    out[0] = B[3] / det;
    out[1] = -B[1] / det;
    out[2] = -B[2] / det;
    out[3] = B[0] / det;
    return true;
  };
  std::vector<double> inv(n * r * r);  // D'[i]⁻¹
  for (std::size_t i = 0; i < n; ++i) {
    double* Di = &D[i * r * r];
    if (i > 0) {
      const double* Li = &L[i * r * r];
      const double* Pi = &inv[(i - 1) * r * r];
      double LP[4];  // L[i]·D'[i−1]⁻¹
      for (std::size_t x = 0; x < r; ++x) {
        for (std::size_t y = 0; y < r; ++y) {
          LP[x * r + y] = 0.0;
          for (std::size_t z = 0; z < r; ++z) LP[x * r + y] += Li[x * r + z] * Pi[z * r + y];
        }
      }
      for (std::size_t x = 0; x < r; ++x) {
        for (std::size_t y = 0; y < r; ++y) {
          for (std::size_t z = 0; z < r; ++z) Di[x * r + y] -= LP[x * r + z] * Li[y * r + z];
        }
        for (std::size_t z = 0; z < r; ++z) b[i * r + x] -= LP[x * r + z] * b[(i - 1) * r + z];
      }
    }
    if (!inverse(Di, &inv[i * r * r])) return false;
  }
  std::vector<double> y(m);
  for (std::size_t i = n; i-- > 0;) {
    double rhs[2] = {b[i * r], r == 2 ? b[i * r + 1] : 0.0};
    if (i + 1 < n) {  // − L[i+1]ᵀ·y[i+1]
      const double* Ln = &L[(i + 1) * r * r];
      for (std::size_t x = 0; x < r; ++x) {
        for (std::size_t z = 0; z < r; ++z) rhs[x] -= Ln[z * r + x] * y[(i + 1) * r + z];
      }
    }
    const double* Pi = &inv[i * r * r];
    for (std::size_t x = 0; x < r; ++x) {
      y[i * r + x] = 0.0;
      for (std::size_t z = 0; z < r; ++z) y[i * r + x] += Pi[x * r + z] * rhs[z];
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    v[i] = points[i].v ? *points[i].v : y[i * r] * scale[i * r];
    if (quintic) a[i] = points[i].a ? *points[i].a : y[i * r + 1] * scale[i * r + 1];
  }
  return true;
}

}  // namespace

Expected<SegmentTrajectory> SegmentTrajectory::cubic(std::span<const ViaPoint> points,
                                                     const ViaPointSource& from) {
  if (Error errors = check_segments(points, from, true); !errors.empty()) return errors;
  std::vector<double> v, a;
  if (!free_derivatives(points, false, v, a)) {
    return Error(points_label(from) + ": the free velocities are not determined (singular)");
  }
  SegmentTrajectory traj;
  traj.n_segments_ = points.size() - 1;
  traj.t_.resize(points.size());
  traj.c_.resize(traj.n_segments_);
  for (std::size_t k = 0; k < points.size(); ++k) traj.t_[k] = points[k].t_s;
  for (std::size_t k = 0; k < traj.n_segments_; ++k) {
    const double T = points[k + 1].t_s - points[k].t_s;
    const double d = points[k + 1].q - points[k].q;
    const double v0 = v[k] * T, v1 = v[k + 1] * T;
    traj.c_[k] = {points[k].q, v0, 3.0 * d - 2.0 * v0 - v1, -2.0 * d + v0 + v1, 0.0, 0.0};
  }
  return traj;
}

Expected<SegmentTrajectory> SegmentTrajectory::quintic(std::span<const ViaPoint> points,
                                                       const ViaPointSource& from) {
  if (Error errors = check_segments(points, from, false); !errors.empty()) return errors;
  std::vector<double> v, a;
  if (!free_derivatives(points, true, v, a)) {
    return Error(points_label(from) + ": the free derivatives are not determined (singular)");
  }
  const std::size_t n = points.size();
  const std::size_t segments = n - 1;
  SegmentTrajectory traj;
  traj.n_segments_ = segments;
  traj.t_.resize(n);
  traj.c_.resize(segments);
  for (std::size_t k = 0; k < n; ++k) traj.t_[k] = points[k].t_s;
  for (std::size_t k = 0; k < segments; ++k) {
    const double T = points[k + 1].t_s - points[k].t_s;
    const double d = points[k + 1].q - points[k].q;
    const double V0 = v[k] * T, V1 = v[k + 1] * T;
    const double A0 = a[k] * T * T, A1 = a[k + 1] * T * T;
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
