// SPDX-License-Identifier: MIT
#include "kiloservo/traj/polynomial_trajectory.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "allocation_counter.hpp"
#include "exact_reference.hpp"
#include "kiloservo/core/random.hpp"

namespace kiloservo::traj {
namespace {

using testing::ExactPolynomial;

// The scale errors are measured against: the position range, or the velocity/acceleration
// times span^k if those are larger (so constant-position data still has a scale).
double natural_scale(std::span<const ViaPoint> points) {
  double lo = points.front().q, hi = lo, vmax = 0.0, amax = 0.0;
  for (const auto& p : points) {
    lo = std::min(lo, p.q);
    hi = std::max(hi, p.q);
    if (p.v) vmax = std::max(vmax, std::abs(*p.v));
    if (p.a) amax = std::max(amax, std::abs(*p.a));
  }
  const double span = points.size() > 1 ? points.back().t_s - points.front().t_s : 1.0;
  return std::max({hi - lo, vmax * span, amax * span * span, 1e-300});
}

// Pitch-like via points: times k + jitter from t0, positions 240 µm apart with 11 % relative
// standard deviation of the spacing, velocity 240 µm/s at each (the paper's set-up).
std::vector<ViaPoint> feature_points(std::size_t n, double t0, std::uint64_t seed,
                                     bool with_velocity = true, bool with_acceleration = false) {
  Xoshiro256pp rng(seed);
  NormalSampler normal;
  std::vector<ViaPoint> points;
  double q = 1000.0;
  for (std::size_t k = 0; k < n; ++k) {
    ViaPoint p;
    p.t_s = t0 + static_cast<double>(k) + (k == 0 ? 0.0 : rng.uniform(-0.1, 0.1));
    p.q = q;
    if (with_velocity) p.v = 240.0;
    if (with_acceleration) p.a = 0.0;
    points.push_back(p);
    q += 240.0 * (1.0 + 0.11 * normal(rng));
  }
  return points;
}

struct Accuracy {
  double constraint = 0.0;  // max over conditions of |error| · span^order / scale
  double sample_q = 0.0;    // max over samples of |q error| / position range of the via points
  double sample_vaj = 0.0;  // max over samples of |v, a, j error| / that quantity's peak |value|
};

Accuracy measure(const PolynomialTrajectory& traj, std::span<const ViaPoint> points,
                 const ExactPolynomial& exact) {
  Accuracy acc;
  const double scale = natural_scale(points);
  const double span = points.back().t_s - points.front().t_s;
  for (const auto& p : points) {
    const State s = traj.at(p.t_s);
    acc.constraint = std::max(acc.constraint, std::abs(s.q - p.q) / scale);
    if (p.v) acc.constraint = std::max(acc.constraint, std::abs(s.v - *p.v) * span / scale);
    if (p.a) acc.constraint = std::max(acc.constraint, std::abs(s.a - *p.a) * span * span / scale);
  }
  constexpr int kSamples = 300;
  std::array<double, 4> peak{}, error{};
  for (int i = 0; i <= kSamples; ++i) {
    const double t = points.front().t_s + span * i / kSamples;
    const State s = traj.at(t);
    const std::array<double, 4> got = {s.q, s.v, s.a, s.j};
    for (std::size_t d = 0; d < 4; ++d) {
      const double want = exact.at(t, static_cast<int>(d));
      peak[d] = std::max(peak[d], std::abs(want));
      error[d] = std::max(error[d], std::abs(got[d] - want));
    }
  }
  acc.sample_q = error[0] / scale;
  for (std::size_t d = 1; d < 4; ++d) acc.sample_vaj = std::max(acc.sample_vaj, error[d] / peak[d]);
  return acc;
}

void report(int degree, double t0, std::uint64_t seed, const Accuracy& acc) {
  std::printf(
      "degree %d, t0 %6.0f s, seed %llu: constraints %.2e of range, samples q %.2e of range, "
      "v/a/j %.2e of peak\n",
      degree, t0, static_cast<unsigned long long>(seed), acc.constraint, acc.sample_q,
      acc.sample_vaj);
}

TEST(PolynomialTrajectory, MatchesExactReferenceAtDegree15) {
  for (const double t0 : {0.0, 1000.0}) {
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {
      const auto points = feature_points(8, t0, seed);
      auto traj = PolynomialTrajectory::create(points);
      ASSERT_TRUE(traj) << traj.error().what();
      ASSERT_EQ(traj->degree(), 15U);
      const auto exact = ExactPolynomial::solve(points);
      const Accuracy acc = measure(*traj, points, exact);
      report(15, t0, seed, acc);
      EXPECT_LE(acc.constraint, 1e-12) << "seed " << seed << " t0 " << t0;
      EXPECT_LE(acc.sample_q, 1e-12) << "seed " << seed << " t0 " << t0;
      EXPECT_LE(acc.sample_vaj, 1e-12) << "seed " << seed << " t0 " << t0;
    }
  }
}

TEST(PolynomialTrajectory, MatchesExactReferenceAtDegree31) {
  for (const double t0 : {0.0, 1000.0}) {
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      const auto points = feature_points(16, t0, seed);
      auto traj = PolynomialTrajectory::create(points);
      ASSERT_TRUE(traj) << traj.error().what();
      ASSERT_EQ(traj->degree(), 31U);
      const auto exact = ExactPolynomial::solve(points);
      const Accuracy acc = measure(*traj, points, exact);
      report(31, t0, seed, acc);
      EXPECT_LE(acc.constraint, 1e-9) << "seed " << seed << " t0 " << t0;
      EXPECT_LE(acc.sample_q, 1e-9) << "seed " << seed << " t0 " << t0;
      EXPECT_LE(acc.sample_vaj, 1e-9) << "seed " << seed << " t0 " << t0;
    }
  }
}

TEST(PolynomialTrajectory, MatchesExactReferenceWithAccelerationsAndGaps) {
  // Velocities and accelerations at some points, an acceleration without velocity at another.
  auto points = feature_points(6, 1000.0, 7);
  points[1].a = 10.0;
  points[3].v.reset();
  points[3].a = -20.0;  // Birkhoff condition
  points[5].a = 0.0;
  auto traj = PolynomialTrajectory::create(points);
  ASSERT_TRUE(traj) << traj.error().what();
  EXPECT_EQ(traj->degree(), count_constraints(points) - 1);
  const Accuracy acc = measure(*traj, points, ExactPolynomial::solve(points));
  EXPECT_LE(acc.constraint, 1e-12);
  EXPECT_LE(acc.sample_q, 1e-12);
  EXPECT_LE(acc.sample_vaj, 1e-12);
}

// The condition numbers behind the design: the paper's raw-time confluent Vandermonde matrix
// against the scaled-time Newton basis this module solves in (both ‖·‖₁, computed exactly).
TEST(PolynomialTrajectory, NewtonFormIsFarBetterConditionedThanRawVandermonde) {
  using testing::Rational;
  for (const std::size_t n : {std::size_t{8}, std::size_t{16}}) {
    for (const double t0 : {0.0, 1000.0}) {
      const auto points = feature_points(n, t0, 1);
      const auto raw = testing::confluent_vandermonde(testing::exact_rows(points, Rational(0)));
      auto traj = PolynomialTrajectory::create(points);
      ASSERT_TRUE(traj);
      // Newton basis matrix in s: row (point, order d) holds d-th derivatives of π_i at s_point.
      const auto z = traj->nodes();
      const std::size_t m = z.size();
      testing::RationalMatrix newton(m, std::vector<Rational>(m));
      std::size_t r = 0;
      for (const auto& p : points) {
        const Rational s =
            (Rational(p.t_s) - Rational(traj->t_mid_s())) / Rational(traj->half_span_s());
        for (int d = 0; d <= (p.v ? 1 : 0); ++d, ++r) {
          Rational v0 = 1, v1 = 0;  // π_i and π_i' at s
          for (std::size_t i = 0; i < m; ++i) {
            newton[r][i] = d == 0 ? v0 : v1;
            const Rational diff = s - Rational(z[i]);
            v1 = v1 * diff + v0;
            v0 = v0 * diff;
          }
        }
      }
      const double k_raw = testing::exact_condition_1(raw);
      const double k_newton = testing::exact_condition_1(newton);
      std::printf("degree %zu, t0 %6.0f s: cond1 raw Vandermonde %.2e, scaled Newton basis %.2e\n",
                  2 * n - 1, t0, k_raw, k_newton);
      EXPECT_LT(k_newton, 1e-6 * k_raw);
    }
  }
}

// Thousands of random via-point sets: random sizes, spacing, offsets and constraint patterns.
TEST(PolynomialTrajectory, MeetsEveryConstraintOnRandomInputs) {
  const std::uint64_t seed = 20240401;
  std::printf("seed %llu\n", static_cast<unsigned long long>(seed));
  Xoshiro256pp rng(seed);
  int cases = 0, birkhoff = 0, rejected = 0;
  double worst = 0.0;
  for (int trial = 0; trial < 4000; ++trial) {
    const auto n = static_cast<std::size_t>(1 + rng() % 16);
    const double offset = std::array<double, 4>{0.0, 1000.0, -5e4, 0.25}[rng() % 4];
    const double q_scale = std::pow(10.0, rng.uniform(-2.0, 4.0));
    std::vector<ViaPoint> points;
    double t = offset;
    bool gaps = false;
    for (std::size_t k = 0; k < n; ++k) {
      ViaPoint p;
      p.t_s = t;
      t += rng.uniform(0.5, 1.5);
      p.q = q_scale * rng.uniform(-1.0, 1.0);
      const auto pattern = rng() % 8;
      if (pattern >= 3) p.v = q_scale * rng.uniform(-1.0, 1.0);
      if (pattern >= 6 || pattern == 1) p.a = q_scale * rng.uniform(-1.0, 1.0);
      gaps = gaps || (p.a && !p.v);
      points.push_back(p);
    }
    if (count_constraints(points) > 32) continue;
    PolynomialTrajectory traj;
    const SolveResult result = traj.solve(points);
    if (!result.ok()) {
      // Only Birkhoff conditions may fail to determine the polynomial.
      ASSERT_TRUE(gaps) << "trial " << trial << ": " << to_string(result.status);
      ++rejected;
      continue;
    }
    ++cases;
    birkhoff += gaps ? 1 : 0;
    // Random data with random velocities and accelerations gives polynomials far larger than
    // the data between the points; no double representation evaluates those to a fraction of
    // the data range, so errors here are measured against the polynomial's own size too.
    const double span = n > 1 ? points.back().t_s - points.front().t_s : 1.0;
    double scale = natural_scale(points);
    for (int i = 0; i <= 200; ++i) {
      const State s = traj.at(points.front().t_s + span * i / 200.0);
      scale = std::max({scale, std::abs(s.q - points.front().q), std::abs(s.v) * span,
                        std::abs(s.a) * span * span});
    }
    const double tol = 1e-11 * std::max(1.0, result.amplification);
    for (std::size_t k = 0; k < n; ++k) {
      const auto& p = points[k];
      const State s = traj.at(p.t_s);
      double e = std::abs(s.q - p.q) / scale;
      if (p.v) e = std::max(e, std::abs(s.v - *p.v) * span / scale);
      if (p.a) e = std::max(e, std::abs(s.a - *p.a) * span * span / scale);
      worst = std::max(worst, e / std::max(1.0, result.amplification));
      ASSERT_LE(e, tol) << "seed " << seed << " trial " << trial << " point " << k << " of " << n
                        << ", degree " << traj.degree() << ", amplification "
                        << result.amplification << ", t " << p.t_s;
    }
  }
  std::printf("%d solved (%d with Birkhoff conditions), %d rejected; worst error %.2e\n", cases,
              birkhoff, rejected, worst);
  EXPECT_GT(cases, 3000);
}

TEST(PolynomialTrajectory, FifteenDegreeVelocityOnlyGivesDegreeFifteen) {
  const auto points = feature_points(8, 0.0, 3);
  auto traj = PolynomialTrajectory::create(points);
  ASSERT_TRUE(traj);
  EXPECT_EQ(traj->degree(), 15U);
  EXPECT_DOUBLE_EQ(traj->t_begin_s(), points.front().t_s);
  EXPECT_DOUBLE_EQ(traj->t_end_s(), points.back().t_s);
}

TEST(PolynomialTrajectory, SinglePointIsItsTaylorPolynomial) {
  const ViaPoint p{2.0, 5.0, 1.0, 4.0};
  auto traj = PolynomialTrajectory::create(std::span(&p, 1));
  ASSERT_TRUE(traj);
  EXPECT_EQ(traj->degree(), 2U);
  const State s = traj->at(3.0);
  EXPECT_NEAR(s.q, 5.0 + 1.0 + 2.0, 1e-12);
  EXPECT_NEAR(s.v, 1.0 + 4.0, 1e-12);
  EXPECT_NEAR(s.a, 4.0, 1e-12);
}

TEST(PolynomialTrajectory, ReportsTimesNotIncreasing) {
  const std::vector<ViaPoint> points = {{0.0, 0.0}, {1.0, 1.0}, {1.0, 2.0}, {0.5, 3.0}};
  auto traj = PolynomialTrajectory::create(points);
  ASSERT_FALSE(traj);
  ASSERT_EQ(traj.error().messages().size(), 2U);
  EXPECT_EQ(traj.error().messages()[0], "via point 2: time 1.0 is not after time 1.0 of point 1");
  EXPECT_EQ(traj.error().messages()[1], "via point 3: time 0.5 is not after time 1.0 of point 2");
}

TEST(PolynomialTrajectory, ReportsEveryNonFiniteValue) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const std::vector<ViaPoint> points = {{0.0, nan}, {1.0, 1.0, inf}, {2.0, 2.0, 0.0, -inf}};
  auto traj = PolynomialTrajectory::create(points);
  ASSERT_FALSE(traj);
  const auto& m = traj.error().messages();
  ASSERT_EQ(m.size(), 3U);
  EXPECT_EQ(m[0], "via point 0: position nan is not finite");
  EXPECT_EQ(m[1], "via point 1: velocity inf is not finite");
  EXPECT_EQ(m[2], "via point 2: acceleration -inf is not finite");
}

TEST(PolynomialTrajectory, ReportsTooManyConstraintsWithTheMaximum) {
  std::vector<ViaPoint> points;
  for (int k = 0; k < 33; ++k) points.push_back({double(k), double(k), 1.0});
  auto traj = PolynomialTrajectory::create(points);
  ASSERT_FALSE(traj);
  EXPECT_EQ(traj.error().what(),
            "via points: 66 conditions (positions, velocities and accelerations) exceed the "
            "single polynomial's maximum of 64 (degree 63; the piecewise methods, segments and "
            "quintic, take any number)");
  PolynomialTrajectory rt;
  EXPECT_EQ(rt.solve(points).status, SolveStatus::kTooManyConstraints);
}

TEST(PolynomialTrajectory, ReportsEmptyInput) {
  auto traj = PolynomialTrajectory::create({});
  ASSERT_FALSE(traj);
  EXPECT_EQ(traj.error().what(), "via points: none given: at least one is needed");
}

TEST(PolynomialTrajectory, NamesSourceAndLineInMessages) {
  const std::vector<ViaPoint> points = {{0.0, 0.0}, {0.0, 1.0}};
  const std::size_t lines[] = {2, 5};
  auto traj = PolynomialTrajectory::create(points, {"points.csv", lines});
  ASSERT_FALSE(traj);
  EXPECT_EQ(traj.error().what(),
            "points.csv:5: via point 1: time 0.0 is not after time 0.0 of point 0");
}

TEST(PolynomialTrajectory, RejectsSingularAccelerationWithoutVelocity) {
  // Three equally spaced points, acceleration at the middle one only: the cubic correction term
  // (t−t0)(t−t1)(t−t2) has zero second derivative there, so no polynomial is singled out.
  const std::vector<ViaPoint> points = {{0.0, 0.0}, {1.0, 1.0, std::nullopt, 0.5}, {2.0, 3.0}};
  auto traj = PolynomialTrajectory::create(points);
  ASSERT_FALSE(traj);
  EXPECT_EQ(traj.error().what(),
            "via point 1: acceleration 0.5 without a velocity at this point makes the system "
            "singular: no unique polynomial meets it (give the velocity too, or leave the "
            "acceleration free)");
}

TEST(PolynomialTrajectory, MeetsSolvableAccelerationWithoutVelocity) {
  const std::vector<ViaPoint> points = {{0.0, 0.0, std::nullopt, 2.0}, {1.0, 3.0}};
  auto traj = PolynomialTrajectory::create(points);
  ASSERT_TRUE(traj) << traj.error().what();
  EXPECT_EQ(traj->degree(), 2U);  // q = t² + 2t
  EXPECT_NEAR(traj->at(0.0).a, 2.0, 1e-13);
  EXPECT_NEAR(traj->at(1.0).q, 3.0, 1e-13);
  EXPECT_NEAR(traj->at(0.5).v, 3.0, 1e-13);
}

TEST(PolynomialTrajectory, FailedSolveKeepsThePreviousTrajectory) {
  auto traj = PolynomialTrajectory::create(feature_points(8, 0.0, 1));
  ASSERT_TRUE(traj);
  const State before = traj->at(2.5);
  std::vector<ViaPoint> bad = feature_points(8, 0.0, 2);
  bad[4].t_s = bad[3].t_s;
  const SolveResult result = traj->solve(bad);
  EXPECT_EQ(result.status, SolveStatus::kTimesNotIncreasing);
  EXPECT_EQ(result.point, 4U);
  const State after = traj->at(2.5);
  EXPECT_EQ(before.q, after.q);
  EXPECT_EQ(before.v, after.v);
}

TEST(PolynomialTrajectory, SolveAndEvaluateAllocateNothing) {
  const auto points = feature_points(16, 1000.0, 5);
  PolynomialTrajectory traj;
  double sink = 0.0;
  {
    kiloservo::testing::AllocationCounter counter;
    ASSERT_TRUE(traj.solve(points).ok());
    for (int i = 0; i < 100; ++i) {
      const State s = traj.at(1000.0 + 0.15 * i);
      sink += s.q + s.v + s.a + s.j + traj.position(1000.0 + 0.1 * i);
    }
    EXPECT_EQ(counter.count(), 0U);
  }
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
}  // namespace kiloservo::traj
