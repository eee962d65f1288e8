// SPDX-License-Identifier: MIT
#include "kiloservo/sim/detail/gauss_legendre.hpp"

#include <cmath>
#include <numbers>

namespace kiloservo::sim::detail {

QuadratureRule gauss_legendre(int n) {
  QuadratureRule rule;
  const auto count = static_cast<std::size_t>(n);
  rule.nodes.resize(count);
  rule.weights.resize(count);
  for (int i = 0; i < n; ++i) {
    // Chebyshev-like first guess of the i-th root of P_n, refined by Newton's method.
    double x = std::cos(std::numbers::pi * (i + 0.75) / (n + 0.5));
    double dp = 1.0;
    for (int iter = 0; iter < 100; ++iter) {
      double p0 = 1.0;
      double p1 = x;
      for (int k = 2; k <= n; ++k) {
        const double p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
      }
      dp = n * (x * p1 - p0) / (x * x - 1.0);
      const double dx = p1 / dp;
      x -= dx;
      if (std::abs(dx) < 1e-16) break;
    }
    const auto k = static_cast<std::size_t>(i);
    rule.nodes[k] = 0.5 * x;
    rule.weights[k] = 1.0 / ((1.0 - x * x) * dp * dp);  // 2/((1-x²)P'²), halved for [-½, ½]
  }
  return rule;
}

QuadratureRule midpoint_rule(int n) {
  QuadratureRule rule;
  for (int i = 0; i < n; ++i) {
    rule.nodes.push_back((i + 0.5) / n - 0.5);
    rule.weights.push_back(1.0 / n);
  }
  return rule;
}

}  // namespace kiloservo::sim::detail
