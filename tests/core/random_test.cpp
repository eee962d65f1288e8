// SPDX-License-Identifier: MIT
#include "kiloservo/core/random.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace kiloservo {
namespace {

TEST(Random, SameSeedAndStreamGiveTheSameNumbers) {
  Xoshiro256pp a(42, 7), b(42, 7), c(42, 8);
  bool differs = false;
  for (int i = 0; i < 100; ++i) {
    const auto x = a();
    EXPECT_EQ(x, b());
    differs |= x != c();
  }
  EXPECT_TRUE(differs);
}

TEST(Random, NormalSamplerHasUnitMomentsAndGaussianTails) {
  Xoshiro256pp rng(1234);
  const NormalSampler normal;
  constexpr int kN = 2'000'000;
  double s1 = 0, s2 = 0, s3 = 0, s4 = 0;
  int beyond2 = 0, beyond35 = 0;
  for (int i = 0; i < kN; ++i) {
    const double x = normal(rng);
    s1 += x, s2 += x * x, s3 += x * x * x, s4 += x * x * x * x;
    beyond2 += std::abs(x) > 2.0;
    beyond35 += std::abs(x) > 3.5;
  }
  EXPECT_NEAR(s1 / kN, 0.0, 0.003);
  EXPECT_NEAR(s2 / kN, 1.0, 0.004);
  EXPECT_NEAR(s3 / kN, 0.0, 0.01);
  EXPECT_NEAR(s4 / kN, 3.0, 0.03);
  EXPECT_NEAR(static_cast<double>(beyond2) / kN, 0.0455003, 0.0005);    // 2 P(Z > 2)
  EXPECT_NEAR(static_cast<double>(beyond35) / kN, 4.6525e-4, 0.00006);  // the ziggurat's tail
}

TEST(Random, BinnedNormalsHaveUnitMomentsAndGaussianTails) {
  Xoshiro256pp rng(4321);
  Xoshiro256ppx4 lanes(rng);
  const NormalSampler normal;
  std::vector<std::uint32_t> bits(2'000'001);
  lanes.fill(bits.data(), bits.size());
  std::vector<float> v(bits.size());
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = normal.from_bits(rng, bits[i]);
  double s1 = 0, s2 = 0, s4 = 0;
  std::size_t beyond2 = 0, beyond35 = 0;
  for (const float f : v) {
    const double x = f;
    s1 += x, s2 += x * x, s4 += x * x * x * x;
    beyond2 += std::abs(x) > 2.0;
    beyond35 += std::abs(x) > 3.5;
  }
  const auto n = static_cast<double>(v.size());
  EXPECT_NEAR(s1 / n, 0.0, 0.003);
  EXPECT_NEAR(s2 / n, 1.0, 0.004);
  EXPECT_NEAR(s4 / n, 3.0, 0.03);
  EXPECT_NEAR(static_cast<double>(beyond2) / n, 0.0455003, 0.0005);
  EXPECT_NEAR(static_cast<double>(beyond35) / n, 4.6525e-4, 0.00006);
  // The shape: 0.25-wide bins against the exact Gaussian mass (chi-square, 39 degrees of freedom:
  // 99.9 % of draws of a true Gaussian stay below 73).
  double chi2 = 0.0;
  for (int b = -20; b < 20; ++b) {
    const double lo = b * 0.25, hi = lo + 0.25;
    const double p = 0.5 * (std::erfc(-hi / std::sqrt(2.0)) - std::erfc(-lo / std::sqrt(2.0)));
    std::size_t count = 0;
    for (const float f : v) count += f >= lo && f < hi;
    const double expected = p * n;
    chi2 += (static_cast<double>(count) - expected) * (static_cast<double>(count) - expected) /
            expected;
  }
  EXPECT_LT(chi2, 73.0);
}

TEST(Random, UniformIsInTheHalfOpenUnitInterval) {
  Xoshiro256pp rng(5);
  double lo = 1, hi = 0, sum = 0;
  for (int i = 0; i < 100000; ++i) {
    const double u = rng.uniform();
    lo = std::min(lo, u), hi = std::max(hi, u), sum += u;
  }
  EXPECT_GE(lo, 0.0);
  EXPECT_LT(hi, 1.0);
  EXPECT_NEAR(sum / 100000, 0.5, 0.003);
}

TEST(Xoshiro256ppx4, IsSeededDeterministicallyAndFillsAnyLength) {
  Xoshiro256pp a(7, 3);
  Xoshiro256pp b(7, 3);
  Xoshiro256ppx4 lanes_a(a);
  Xoshiro256ppx4 lanes_b(b);
  std::vector<std::uint32_t> x(619), y(619);
  lanes_a.fill(x.data(), x.size());
  lanes_b.fill(y.data(), 13);  // a partial step discards its other words
  lanes_b.fill(y.data() + 13, 3);
  EXPECT_EQ(x[0], y[0]);
  EXPECT_EQ(x[12], y[12]);
  EXPECT_NE(x[13], y[13]);  // words 13..15 of the second step vs 0..2 of the third (2^-32)
  // Uniform bits: every bit set about half the time.
  std::vector<std::uint32_t> many(1 << 20);
  lanes_a.fill(many.data(), many.size());
  for (int bit = 0; bit < 32; ++bit) {
    double ones = 0;
    for (std::uint32_t w : many) ones += (w >> bit) & 1U;
    EXPECT_NEAR(ones / static_cast<double>(many.size()), 0.5, 0.003) << "bit " << bit;
  }
}

}  // namespace
}  // namespace kiloservo
