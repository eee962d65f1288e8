// SPDX-License-Identifier: MIT
// An independent exact reference for the trajectory tests: the confluent Vandermonde system of
// the via points in the monomial basis, solved by Gaussian elimination over the rationals (GMP),
// then evaluated exactly. Every double input converts to a rational exactly, so the only error
// left in a comparison is the code under test's.
#pragma once

#include <gmpxx.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <span>
#include <stdexcept>
#include <vector>

#include "kiloservo/traj/via_point.hpp"

namespace kiloservo::traj::testing {

using Rational = mpq_class;
using RationalMatrix = std::vector<std::vector<Rational>>;

// d-th derivative of u^i, times the row's factor: i!/(i−d)! u^(i−d).
inline Rational monomial_derivative(std::size_t i, int d, const Rational& u) {
  if (static_cast<int>(i) < d) return 0;
  Rational factor = 1;
  for (int k = 0; k < d; ++k) factor *= static_cast<long>(i) - k;
  Rational power = 1;
  for (std::size_t k = 0; k + static_cast<std::size_t>(d) < i; ++k) power *= u;
  return factor * power;
}

struct ExactRow {
  Rational u;  // time relative to the origin
  int order;   // 0: position, 1: velocity, 2: acceleration
  Rational value;
};

inline std::vector<ExactRow> exact_rows(std::span<const ViaPoint> points, const Rational& origin) {
  std::vector<ExactRow> rows;
  for (const auto& p : points) {
    const Rational u = Rational(p.t_s) - origin;
    rows.push_back({u, 0, Rational(p.q)});
    if (p.v) rows.push_back({u, 1, Rational(*p.v)});
    if (p.a) rows.push_back({u, 2, Rational(*p.a)});
  }
  return rows;
}

inline RationalMatrix confluent_vandermonde(const std::vector<ExactRow>& rows) {
  const std::size_t n = rows.size();
  RationalMatrix m(n, std::vector<Rational>(n));
  for (std::size_t r = 0; r < n; ++r) {
    for (std::size_t i = 0; i < n; ++i) m[r][i] = monomial_derivative(i, rows[r].order, rows[r].u);
  }
  return m;
}

// Solves m·x = b exactly (m square, non-singular); throws if singular.
inline std::vector<Rational> exact_solve(RationalMatrix m, std::vector<Rational> b) {
  const std::size_t n = m.size();
  for (std::size_t col = 0; col < n; ++col) {
    std::size_t pivot = col;
    while (pivot < n && sgn(m[pivot][col]) == 0) ++pivot;
    if (pivot == n) throw std::runtime_error("exact reference: singular system");
    std::swap(m[pivot], m[col]);
    std::swap(b[pivot], b[col]);
    for (std::size_t r = col + 1; r < n; ++r) {
      if (sgn(m[r][col]) == 0) continue;
      const Rational f = m[r][col] / m[col][col];
      for (std::size_t x = col; x < n; ++x) m[r][x] -= f * m[col][x];
      b[r] -= f * b[col];
    }
  }
  std::vector<Rational> x(n);
  for (std::size_t r = n; r-- > 0;) {
    Rational sum = b[r];
    for (std::size_t k = r + 1; k < n; ++k) sum -= m[r][k] * x[k];
    x[r] = sum / m[r][r];
  }
  return x;
}

// The exact interpolant: monomial coefficients in u = t − origin.
struct ExactPolynomial {
  Rational origin;
  std::vector<Rational> coefficients;

  static ExactPolynomial solve(std::span<const ViaPoint> points) {
    ExactPolynomial p;
    p.origin = Rational(points.front().t_s);
    const auto rows = exact_rows(points, p.origin);
    std::vector<Rational> b;
    for (const auto& r : rows) b.push_back(r.value);
    p.coefficients = exact_solve(confluent_vandermonde(rows), b);
    return p;
  }
  // d-th derivative at time t, d ≤ 3: Horner in 1024-bit floating point on the exact
  // coefficients (error far below 1e-200 of the value; exact rationals would be much slower).
  [[nodiscard]] double at(double t_s, int d) const {
    constexpr mp_bitcnt_t kBits = 1024;
    if (floats.size() != coefficients.size()) {
      floats.clear();
      for (const auto& c : coefficients) floats.emplace_back(c, kBits);
    }
    const mpf_class u(mpf_class(t_s, kBits) - mpf_class(origin, kBits), kBits);
    mpf_class sum(0, kBits);
    for (std::size_t i = coefficients.size(); i-- > static_cast<std::size_t>(d);) {
      long factor = 1;
      for (int k = 0; k < d; ++k) factor *= static_cast<long>(i) - k;
      sum = sum * u + floats[i] * factor;
    }
    return sum.get_d();
  }
  mutable std::vector<mpf_class> floats;
};

// ‖A‖₁·‖A⁻¹‖₁, with A⁻¹ computed exactly.
inline double exact_condition_1(const RationalMatrix& a) {
  const std::size_t n = a.size();
  auto norm1 = [n](const RationalMatrix& m) {
    double best = 0.0;
    for (std::size_t c = 0; c < n; ++c) {
      Rational sum = 0;
      for (std::size_t r = 0; r < n; ++r) sum += abs(m[r][c]);
      best = std::max(best, sum.get_d());
    }
    return best;
  };
  RationalMatrix inv(n, std::vector<Rational>(n));
  for (std::size_t c = 0; c < n; ++c) {
    std::vector<Rational> e(n, 0);
    e[c] = 1;
    const auto x = exact_solve(a, e);
    for (std::size_t r = 0; r < n; ++r) inv[r][c] = x[r];
  }
  return norm1(a) * norm1(inv);
}

}  // namespace kiloservo::traj::testing
