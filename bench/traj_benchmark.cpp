// SPDX-License-Identifier: MIT
// traj: solve and evaluation of the via-point polynomial, the re-planner, and, in the same
// binary, the paper's method as the naive baseline: a dense Eigen LU solve of the raw-time
// confluent Vandermonde system for monomial coefficients. The baseline reports its condition
// number (2-norm, from an SVD in long double) and how well its coefficients meet the constraints.
#include <benchmark/benchmark.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <vector>

#include "kiloservo/core/random.hpp"
#include "kiloservo/traj/polynomial_trajectory.hpp"
#include "kiloservo/traj/replanner.hpp"

namespace {

using kiloservo::NormalSampler;
using kiloservo::Xoshiro256pp;
using kiloservo::traj::PolynomialTrajectory;
using kiloservo::traj::State;
using kiloservo::traj::ViaPoint;

// The paper's case: n points 1 s apart (jittered), 240 µm pitch with 11 % noise, velocity each.
std::vector<ViaPoint> feature_points(std::size_t n, double t0) {
  Xoshiro256pp rng(1);
  NormalSampler normal;
  std::vector<ViaPoint> points;
  double q = 1000.0;
  for (std::size_t k = 0; k < n; ++k) {
    points.push_back(
        {t0 + static_cast<double>(k) + (k == 0 ? 0.0 : rng.uniform(-0.1, 0.1)), q, 240.0});
    q += 240.0 * (1.0 + 0.11 * normal(rng));
  }
  return points;
}

void BM_PolynomialTrajectory_Solve(benchmark::State& state) {
  const auto points = feature_points(static_cast<std::size_t>(state.range(0)), 1000.0);
  PolynomialTrajectory traj;
  for (auto _ : state) {
    benchmark::DoNotOptimize(traj.solve(points));
    benchmark::ClobberMemory();
  }
  state.counters["degree"] = static_cast<double>(traj.degree());
}
BENCHMARK(BM_PolynomialTrajectory_Solve)->Arg(8)->Arg(16)->ArgName("points");

void BM_PolynomialTrajectory_Evaluate(benchmark::State& state) {
  const auto points = feature_points(static_cast<std::size_t>(state.range(0)), 1000.0);
  auto traj = PolynomialTrajectory::create(points).value();
  double t = 1000.0;
  for (auto _ : state) {
    const State s = traj.at(t);
    benchmark::DoNotOptimize(s);
    t += 0.001;
    if (t > 1007.0) t = 1000.0;
  }
  state.counters["degree"] = static_cast<double>(traj.degree());
}
BENCHMARK(BM_PolynomialTrajectory_Evaluate)->Arg(8)->Arg(16)->ArgName("points");

void BM_Replanner_Replan(benchmark::State& state) {
  const auto horizon = static_cast<std::size_t>(state.range(0));
  auto planner = kiloservo::traj::Replanner::create({horizon, 20000.0, false, 1e-4}).value();
  std::vector<double> features;
  for (std::size_t k = 1; k <= horizon; ++k)
    features.push_back(240.0 * static_cast<double>(k) + 7.0 * std::sin(static_cast<double>(k)));
  const State now{0.0, 20000.0, 0.0};
  for (auto _ : state) {
    benchmark::DoNotOptimize(planner.replan(0.0, now, features));
  }
  state.counters["degree"] = static_cast<double>(planner.trajectory().degree());
}
BENCHMARK(BM_Replanner_Replan)->Arg(7)->Arg(15)->ArgName("horizon");

// The paper's method: raw-time monomials, T a = q, dense partial-pivoting LU.
struct Vandermonde {
  Eigen::MatrixXd t;
  Eigen::VectorXd q;
};

Vandermonde raw_vandermonde(const std::vector<ViaPoint>& points) {
  const auto n = static_cast<Eigen::Index>(kiloservo::traj::count_constraints(points));
  Vandermonde v{Eigen::MatrixXd::Zero(n, n), Eigen::VectorXd::Zero(n)};
  Eigen::Index r = 0;
  for (const auto& p : points) {
    for (int d = 0; d <= (p.v ? 1 : 0); ++d, ++r) {
      for (Eigen::Index i = d; i < n; ++i) {
        double factor = d == 0 ? 1.0 : static_cast<double>(i);
        v.t(r, i) = factor * std::pow(p.t_s, static_cast<double>(i - d));
      }
      v.q(r) = d == 0 ? p.q : *p.v;
    }
  }
  return v;
}

void BM_VandermondeLU_Solve(benchmark::State& state) {
  const double t0 = static_cast<double>(state.range(1));
  const auto points = feature_points(static_cast<std::size_t>(state.range(0)), t0);
  const Vandermonde v = raw_vandermonde(points);
  Eigen::VectorXd a;
  for (auto _ : state) {
    a = v.t.partialPivLu().solve(v.q);
    benchmark::DoNotOptimize(a.data());
  }
  // Quality of the baseline's answer (outside the timed loop).
  using MatrixL = Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic>;
  const MatrixL tl = v.t.cast<long double>();
  const auto sv = Eigen::JacobiSVD<MatrixL>(tl).singularValues();
  state.counters["cond2"] = static_cast<double>(sv(0) / sv(sv.size() - 1));
  state.counters["rel_residual"] = (v.t * a - v.q).norm() / v.q.norm();
  double lo = points.front().q, hi = lo, err = 0.0;
  for (const auto& p : points) {
    lo = std::min(lo, p.q);
    hi = std::max(hi, p.q);
    double q = 0.0;  // Horner on the monomial coefficients, in raw time
    for (Eigen::Index i = a.size(); i-- > 0;) q = q * p.t_s + a(i);
    err = std::max(err, std::abs(q - p.q));
  }
  state.counters["pos_err_of_range"] = err / (hi - lo);
  state.counters["degree"] = static_cast<double>(a.size() - 1);
}
BENCHMARK(BM_VandermondeLU_Solve)
    ->Args({8, 0})
    ->Args({8, 1000})
    ->Args({16, 0})
    ->Args({16, 1000})
    ->ArgNames({"points", "t0"});

}  // namespace

BENCHMARK_MAIN();
