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
  std::array<float, bins + 1> edge{};  // Φ⁻¹ at the bin edges
  for (std::uint32_t k = 1; k <= bins / 2; ++k) {
    const double x = inverse_cdf(static_cast<double>(k) / bins);
    edge[k] = static_cast<float>(x);
    edge[bins - k] = static_cast<float>(-x);
  }
  for (std::uint32_t k = 1; k + 1 < bins; ++k) t.bins[k] = {edge[k], edge[k + 1] - edge[k]};
  t.bins[0].q = edge[1];  // where the lower tail begins (-a; the upper one begins at a)
  return t;
}
}  // namespace

const NormalSampler::Tables& NormalSampler::tables() noexcept {
  static const Tables t = build_tables();
  return t;
}

float NormalSampler::tail(Xoshiro256pp& rng, bool negative) const noexcept {
  // The Gaussian beyond a = |q[1]|, by Marsaglia's exponential method.
  const double a = -t_->bins[0].q;
  double x = 0.0;
  double y = 0.0;
  do {
    x = -std::log1p(-rng.uniform()) / a;
    y = -std::log1p(-rng.uniform());
  } while (y + y < x * x);
  return static_cast<float>(negative ? -(a + x) : a + x);
}

Xoshiro256ppx4::Xoshiro256ppx4(Xoshiro256pp& seeder) noexcept {
  for (int lane = 0; lane < 4; ++lane) {
    for (auto& word : s_) word[lane] = seeder();
    s_[3][lane] |= 1U;  // never the all-zero state
  }
}

namespace {

// The lanes' steps, written once; built twice (portable, and AVX2 on x86-64, where the four lanes
// fit one register). Both give the same words.
__attribute__((always_inline)) inline void fill_lanes(std::uint64_t (&s)[4][4], std::uint32_t* out,
                                                      std::size_t n) noexcept {
  using U64x4 = std::uint64_t __attribute__((vector_size(32)));
  U64x4 s0, s1, s2, s3;
  __builtin_memcpy(&s0, s[0], sizeof s0);
  __builtin_memcpy(&s1, s[1], sizeof s1);
  __builtin_memcpy(&s2, s[2], sizeof s2);
  __builtin_memcpy(&s3, s[3], sizeof s3);
  for (std::size_t i = 0; i < n; i += 8) {
    const U64x4 sum = s0 + s3;
    const U64x4 result = ((sum << 23) | (sum >> 41)) + s0;
    const U64x4 t = s1 << 17;
    s2 ^= s0;
    s3 ^= s1;
    s1 ^= s2;
    s0 ^= s3;
    s2 ^= t;
    s3 = (s3 << 45) | (s3 >> 19);
    // The high words of the four lanes, then the low ones (one permutation of the 32-bit words).
    using U32x8 = std::uint32_t __attribute__((vector_size(32)));
    U32x8 halves;
    __builtin_memcpy(&halves, &result, sizeof halves);
    const U32x8 words = __builtin_shufflevector(halves, halves, 1, 3, 5, 7, 0, 2, 4, 6);
    if (n - i >= 8) {
      __builtin_memcpy(out + i, &words, sizeof words);
      continue;
    }
    for (std::size_t k = 0; k < n - i; ++k) out[i + k] = words[k];
  }
  __builtin_memcpy(s[0], &s0, sizeof s0);
  __builtin_memcpy(s[1], &s1, sizeof s1);
  __builtin_memcpy(s[2], &s2, sizeof s2);
  __builtin_memcpy(s[3], &s3, sizeof s3);
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
__attribute__((target("avx2"))) void fill_lanes_avx2(std::uint64_t (&s)[4][4], std::uint32_t* out,
                                                     std::size_t n) noexcept {
  fill_lanes(s, out, n);
}
bool avx2() noexcept {
  static const bool available = __builtin_cpu_supports("avx2") != 0;
  return available;
}
#endif

}  // namespace

void Xoshiro256ppx4::fill(std::uint32_t* out, std::size_t n) noexcept {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  if (avx2()) {
    fill_lanes_avx2(s_, out, n);
    return;
  }
#endif
  fill_lanes(s_, out, n);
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
