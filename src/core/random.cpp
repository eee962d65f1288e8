// SPDX-License-Identifier: MIT
#include "kiloservo/core/random.hpp"

#include <cmath>
#include <cstdlib>

namespace kiloservo {

namespace {
constexpr double kTailStart = 3.442619855899;       // r: where the base layer's tail begins
constexpr double kLayerArea = 9.91256303526217e-3;  // v: area of each layer
constexpr double kScale = 2147483648.0;             // 2^31

NormalSampler::Tables build_tables() {
  NormalSampler::Tables t;
  double dn = kTailStart;
  double tn = dn;
  const double q = kLayerArea / std::exp(-0.5 * dn * dn);
  t.k[0] = (dn / q) * kScale;
  t.k[1] = 0.0;
  t.w[0] = q / kScale;
  t.w[127] = dn / kScale;
  t.f[0] = 1.0;
  t.f[127] = std::exp(-0.5 * dn * dn);
  for (int i = 126; i >= 1; --i) {
    dn = std::sqrt(-2.0 * std::log(kLayerArea / dn + std::exp(-0.5 * dn * dn)));
    t.k[static_cast<std::size_t>(i) + 1] = (dn / tn) * kScale;
    tn = dn;
    t.f[static_cast<std::size_t>(i)] = std::exp(-0.5 * dn * dn);
    t.w[static_cast<std::size_t>(i)] = dn / kScale;
  }
  for (std::size_t i = 0; i < 128; ++i) t.k_int[i] = static_cast<std::uint32_t>(t.k[i]);
  // Inverse CDF at the bin edges, by Newton's method on Φ(x) = p (lower half; the upper by
  // symmetry).
  auto inverse_cdf = [](double p) {
    double x = 0.0;
    for (int iter = 0; iter < 100; ++iter) {
      const double step = (0.5 * std::erfc(-x / std::sqrt(2.0)) - p) /
                          (std::exp(-0.5 * x * x) / std::sqrt(2.0 * 3.14159265358979323846));
      x -= step;
      if (std::abs(step) < 1e-15) break;
    }
    return x;
  };
  constexpr std::uint32_t bins = NormalSampler::kBins;
  for (std::uint32_t k = 1; k <= bins / 2; ++k) {
    const double x = inverse_cdf(static_cast<double>(k) / bins);
    t.q[k] = static_cast<float>(x);
    t.q[bins - k] = static_cast<float>(-x);
  }
  for (std::uint32_t k = 1; k + 1 < bins; ++k) t.dq[k] = t.q[k + 1] - t.q[k];
  return t;
}
}  // namespace

const NormalSampler::Tables& NormalSampler::tables() noexcept {
  static const Tables t = build_tables();
  return t;
}

float NormalSampler::tail(Xoshiro256pp& rng, bool negative) const noexcept {
  // The Gaussian beyond a = |q[1]|, by Marsaglia's exponential method.
  const double a = t_->q[kBins - 1];
  double x = 0.0;
  double y = 0.0;
  do {
    x = -std::log1p(-rng.uniform()) / a;
    y = -std::log1p(-rng.uniform());
  } while (y + y < x * x);
  return static_cast<float>(negative ? -(a + x) : a + x);
}

double NormalSampler::edge(Xoshiro256pp& rng, std::int32_t hz, std::size_t layer) const noexcept {
  const Tables& t = *t_;
  for (;;) {
    const double x = static_cast<double>(hz) * t.w[layer];
    if (std::abs(static_cast<double>(hz)) < t.k[layer]) return x;  // inside the layer: accept
    if (layer == 0) {  // the tail beyond r, by Marsaglia's exponential method
      double xt = 0.0;
      double yt = 0.0;
      do {
        xt = -std::log1p(-rng.uniform()) / kTailStart;
        yt = -std::log1p(-rng.uniform());
      } while (yt + yt < xt * xt);
      return hz > 0 ? kTailStart + xt : -kTailStart - xt;
    }
    if (t.f[layer] + rng.uniform() * (t.f[layer - 1] - t.f[layer]) < std::exp(-0.5 * x * x)) {
      return x;  // in the wedge, under the density
    }
    const std::uint64_t bits = rng();
    layer = bits & 127U;
    hz = static_cast<std::int32_t>(static_cast<std::uint32_t>(bits >> 32));
  }
}

}  // namespace kiloservo
