// SPDX-License-Identifier: MIT
// The renderer's fast paths against their plain definitions: LevelSampler against the exact
// law of quantise(μ + σZ), interval_profile() against moving_step_pixel(), and ProfileCache.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "kiloservo/core/random.hpp"
#include "kiloservo/sim/detail/digitise_row.hpp"
#include "kiloservo/sim/detail/edge_profile.hpp"
#include "kiloservo/sim/detail/level_sampler.hpp"
#include "kiloservo/sim/detail/profile_cache.hpp"

namespace kiloservo::sim::detail {
namespace {

// P(quantise(μ + σZ) = k), quantise rounding half up and clamping to [0, 255].
double level_probability(int k, double mean, double sigma) {
  const auto cdf = [&](double x) {
    return 0.5 * std::erfc(-(x - mean) / (sigma * std::sqrt(2.0)));
  };
  const double below = k == 0 ? 0.0 : cdf(k - 0.5);
  const double upto = k == 255 ? 1.0 : cdf(k + 0.5);
  return upto - below;
}

void expect_law(double mean, double sigma) {
  const LevelSampler sampler(mean, sigma);
  Xoshiro256pp rng(99);
  constexpr int kDraws = 2'000'000;
  std::vector<double> counts(256, 0.0);
  for (int i = 0; i < kDraws; ++i) counts[sampler(static_cast<std::uint32_t>(rng() >> 32))] += 1;
  // Chi-square over the levels expected at least 20 times, the rest pooled.
  double chi2 = 0.0;
  int cells = 0;
  double pooled_observed = 0.0, pooled_expected = 0.0;
  for (int k = 0; k < 256; ++k) {
    const double expected = level_probability(k, mean, sigma) * kDraws;
    if (expected < 20.0) {
      pooled_observed += counts[static_cast<std::size_t>(k)];
      pooled_expected += expected;
      continue;
    }
    const double d = counts[static_cast<std::size_t>(k)] - expected;
    chi2 += d * d / expected;
    ++cells;
  }
  if (pooled_expected >= 5.0) {
    const double d = pooled_observed - pooled_expected;
    chi2 += d * d / pooled_expected;
    ++cells;
  } else {
    EXPECT_LE(pooled_observed, 30.0) << "levels the law makes rare came up often";
  }
  // 99.9 % of a true sample stay below dof + 3.1·sqrt(2·dof) + 10 for these dof.
  const double dof = cells - 1;
  EXPECT_LT(chi2, dof + 3.1 * std::sqrt(2.0 * dof) + 10.0) << "mean " << mean << " sigma " << sigma;
}

TEST(LevelSampler, DrawsTheExactLawOfTheQuantisedLevel) {
  expect_law(40.0, 2.0);    // the default substrate
  expect_law(190.3, 3.7);   // a feature with shot noise
  expect_law(127.5, 0.3);   // between two levels, narrow
  expect_law(1.2, 4.0);     // clamped at 0
  expect_law(254.0, 5.0);   // clamped at 255
  expect_law(100.0, 60.0);  // wide: most cells straddle nothing, many levels
}

TEST(LevelSampler, WithoutNoiseItIsTheRoundedLevel) {
  for (double mean : {0.0, 0.49, 0.5, 17.2, 17.5, 254.6, 300.0, -3.0}) {
    const LevelSampler sampler(mean, 0.0);
    const double rounded = std::floor(mean + 0.5);
    const auto expected = static_cast<int>(rounded < 0 ? 0 : (rounded > 255 ? 255 : rounded));
    for (std::uint32_t u : {0U, 1U, 0x7fffffffU, 0xfff00000U, 0xffffffffU}) {
      EXPECT_EQ(sampler(u), expected) << "mean " << mean;
    }
  }
}

TEST(DigitiseRow, TheAvx2BuildGivesThePortableBytesAndDrawsTheSameTails) {
  if (!avx2_available()) GTEST_SKIP() << "this CPU has no AVX2";
  const NormalSampler normal;
  for (const bool shaded : {false, true}) {
    for (const double electrons_per_grey : {0.0, 4.0}) {
      for (const double read : {0.0, 2.0, 40.0}) {
        const double shot = electrons_per_grey > 0.0 ? 1.0 / electrons_per_grey : 0.0;
        const LevelSampler substrate(40.0, std::sqrt(read * read + 40.0 * shot));
        const LevelSampler interior(200.0, std::sqrt(read * read + 200.0 * shot));
        DigitiseRow p;
        p.background = 40.0F;
        p.contrast = 160.0F;
        p.read = static_cast<float>(read);
        p.read2 = p.read * p.read;
        p.shot = static_cast<float>(shot);
        p.substrate = &substrate;
        p.interior = &interior;
        p.normal = &normal;
        constexpr int kWidth = 4099;  // not a multiple of 8
        Xoshiro256pp make(5);
        std::vector<float> cov(kWidth), shade(kWidth);
        std::vector<std::uint32_t> bits(kWidth);
        for (std::size_t x = 0; x < kWidth; ++x) {
          const auto r = make() >> 11;
          cov[x] = r % 3 == 0 ? 0.0F : (r % 3 == 1 ? 1.0F : static_cast<float>(make.uniform()));
          shade[x] = static_cast<float>(make.uniform(0.7, 1.0));
          // Every 50th word in an outer bin: the tails are drawn from the generator.
          bits[x] = x % 50 == 0 ? static_cast<std::uint32_t>(make() >> 52)
                                : static_cast<std::uint32_t>(make() >> 32);
        }
        Xoshiro256pp rng_a(11), rng_b(11);
        std::vector<std::uint8_t> a(kWidth), b(kWidth);
        const float* s = shaded ? shade.data() : nullptr;
        digitise_row_portable(p, cov.data(), s, bits.data(), kWidth, rng_a, a.data());
        digitise_row_avx2(p, cov.data(), s, bits.data(), kWidth, rng_b, b.data());
        EXPECT_EQ(a, b) << "shaded " << shaded << " read " << read << " shot " << shot;
        EXPECT_EQ(rng_a(), rng_b());
      }
    }
  }
}

TEST(IntervalProfile, EqualsTheDifferenceOfTheTwoMovingEdges) {
  for (double sigma : {0.0, 0.5, 0.8, 1.5}) {
    for (double motion : {0.0, 5e-5, 0.65, -2.3, 7.0}) {
      const double centre = 31.37;
      const double half = 9.21;
      std::vector<float> out(64, -1.0F);
      interval_profile(out.data(), 3, 60, centre, half, motion, sigma);
      for (int u = 3; u <= 60; ++u) {
        const double expected =
            moving_step_pixel(u, centre - half, -0.5 * motion, 0.5 * motion, sigma) -
            moving_step_pixel(u, centre + half, -0.5 * motion, 0.5 * motion, sigma);
        EXPECT_NEAR(out[static_cast<std::size_t>(u)], expected, 2e-7)
            << "sigma " << sigma << " motion " << motion << " u " << u;
      }
      EXPECT_EQ(out[2], -1.0F);  // nothing outside [from, to]
      EXPECT_EQ(out[61], -1.0F);
    }
  }
}

TEST(HalfPlanePixel, EqualsTheDenseIntegralOverThePixel) {
  // Midpoint rule on 600 × 600 sub-squares: its error is below 2·(h²/24)·max|Φ''|/σ².
  constexpr int kN = 600;
  for (double sigma : {0.0, 0.5, 1.5}) {
    for (double degrees : {0.0, 0.004, 2.0, 30.0, 45.0, 93.0}) {
      const double angle = degrees * 3.14159265358979323846 / 180.0;
      const double nx = std::cos(angle), ny = std::sin(angle);
      for (double d0 : {-1.7, -0.4, 0.0, 0.23, 0.9, 3.0}) {
        double sum = 0.0;
        for (int i = 0; i < kN; ++i) {
          for (int j = 0; j < kN; ++j) {
            const double x = -0.5 + (i + 0.5) / kN;
            const double y = -0.5 + (j + 0.5) / kN;
            const double d = d0 + nx * x + ny * y;
            sum += sigma == 0.0 ? (d > 0.0 ? 1.0 : 0.0) : normal_cdf(d / sigma);
          }
        }
        sum /= static_cast<double>(kN) * kN;
        const double h = 1.0 / kN;
        const double tolerance = sigma == 0.0 ? 2.0 * h : h * h / 12.0 * 0.25 / (sigma * sigma);
        EXPECT_NEAR(half_plane_pixel(d0, std::abs(nx), std::abs(ny), sigma), sum, tolerance)
            << "sigma " << sigma << " angle " << degrees << " d0 " << d0;
      }
    }
  }
}

TEST(ProfileCache, FindsEachKeyOnceAndNeverCachesItsLastSlot) {
  ProfileCache cache(3, 8);
  const ProfileKey a{1.0, 2.0, 0.0, 0, 7};
  const ProfileKey b{1.5, 2.0, 0.0, 0, 7};
  const ProfileKey c{2.5, 2.0, 0.0, 0, 7};
  auto sa = cache.find(a);
  EXPECT_TRUE(sa.fresh);
  sa.values[0] = 42.0F;
  auto sb = cache.find(b);
  EXPECT_TRUE(sb.fresh);
  EXPECT_NE(sa.values, sb.values);
  auto again = cache.find(a);
  EXPECT_FALSE(again.fresh);
  EXPECT_EQ(again.values[0], 42.0F);
  EXPECT_TRUE(cache.find(c).fresh);  // the last slot: used, not kept
  EXPECT_TRUE(cache.find(c).fresh);
  cache.clear();
  EXPECT_TRUE(cache.find(a).fresh);
}

}  // namespace
}  // namespace kiloservo::sim::detail
