// SPDX-License-Identifier: MIT
// Gauss–Legendre nodes and weights on [-½, ½], for the renderer's quadratures.
#pragma once

#include <vector>

namespace kiloservo::sim::detail {

struct QuadratureRule {
  std::vector<double> nodes;    // in [-½, ½]
  std::vector<double> weights;  // sum to 1
};

// n-point Gauss–Legendre rule (Newton iteration on P_n), exact for polynomials of degree 2n - 1.
QuadratureRule gauss_legendre(int n);
// n-point midpoint rule: for integrands with kinks (sharp edges, σ = 0).
QuadratureRule midpoint_rule(int n);

}  // namespace kiloservo::sim::detail
