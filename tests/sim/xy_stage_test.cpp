// SPDX-License-Identifier: MIT
// The plant against closed-form solutions of its equation of motion, and its contracts.
#include "kiloservo/sim/xy_stage.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "allocation_counter.hpp"

namespace kiloservo::sim {
namespace {

XyStage make(const StageConfig& config) {
  auto stage = XyStage::create(config);
  EXPECT_TRUE(stage) << (stage ? "" : stage.error().what());
  return std::move(stage.value());
}

StageConfig no_coulomb() {
  StageConfig c;
  c.x.coulomb_n = 0.0;
  c.y.coulomb_n = 0.0;
  return c;
}

// Runs at the loop's rhythm: 1 ms frames.
void run(XyStage& stage, Vec2 force_n, double duration_s) {
  const int frames = static_cast<int>(std::lround(duration_s / 1e-3));
  for (int k = 0; k < frames; ++k) stage.step(force_n, 1e-3);
}

TEST(XyStage, FreeDecelerationUnderViscousFrictionIsExponential) {
  XyStage stage = make(no_coulomb());
  const double v0 = 0.02;  // m/s
  stage.reset({0.0, 0.0}, {v0 * 1e6, -0.5 * v0 * 1e6});
  for (int k = 1; k <= 500; ++k) {
    stage.step({0.0, 0.0}, 1e-3);
    const double t = k * 1e-3;
    for (int axis = 0; axis < 2; ++axis) {
      const double m = axis == 0 ? 2.0 : 1.0, c = 5.0;
      const double u0 = axis == 0 ? v0 : -0.5 * v0;
      const double v = u0 * std::exp(-c * t / m);
      const double x = u0 * m / c * (1.0 - std::exp(-c * t / m));
      const double v_um = axis == 0 ? stage.velocity_um_s().x : stage.velocity_um_s().y;
      const double x_um = axis == 0 ? stage.position_um().x : stage.position_um().y;
      ASSERT_NEAR(v_um, v * 1e6, 1e-6) << "axis " << axis << " t " << t;
      ASSERT_NEAR(x_um, x * 1e6, 1e-6) << "axis " << axis << " t " << t;
    }
  }
}

TEST(XyStage, ConstantForceWithoutFrictionIsHalfFOverMTSquared) {
  StageConfig c = no_coulomb();
  c.x.viscous_n_s_per_m = 0.0;
  c.y.viscous_n_s_per_m = 0.0;
  XyStage stage = make(c);
  stage.reset();
  run(stage, {3.0, -1.5}, 0.2);
  const double t = 0.2;
  EXPECT_NEAR(stage.position_um().x, 0.5 * 3.0 / 2.0 * t * t * 1e6, 1e-6);
  EXPECT_NEAR(stage.position_um().y, 0.5 * -1.5 / 1.0 * t * t * 1e6, 1e-6);
  EXPECT_NEAR(stage.velocity_um_s().x, 3.0 / 2.0 * t * 1e6, 1e-6);
}

TEST(XyStage, ConstantForceAgainstFrictionFollowsTheAnalyticSolution) {
  // m v' = F − F_c − c v from rest: v = v∞(1 − e^{−ct/m}), v∞ = (F − F_c)/c, and
  // x = v∞ t − v∞ (m/c)(1 − e^{−ct/m}). While v < a few v_s (for ~m v_s / F = 10 µs) the
  // smoothed friction is below F_c: extra momentum ∫F_c(1 − tanh) dt ≈ m F_c v_s ln 2 / F. The
  // fixed 50 µs step does not resolve that short transient, so the bound used is twice that:
  // a velocity offset Δv₀ ≤ 2 F_c v_s / (F − F_c) that then decays viscously.
  XyStage stage = make(StageConfig{});
  stage.reset();
  const double F = 10.0, m = 2.0, c = 5.0, Fc = 0.3, vs = 50e-6;
  run(stage, {F, 0.0}, 0.3);
  const double t = 0.3, vinf = (F - Fc) / c, e = std::exp(-c * t / m);
  const double dv0 = 2.0 * Fc * vs / (F - Fc);
  EXPECT_NEAR(stage.velocity_um_s().x, vinf * (1.0 - e) * 1e6, dv0 * e * 1e6);
  EXPECT_NEAR(stage.position_um().x, (vinf * t - vinf * m / c * (1.0 - e)) * 1e6,
              dv0 * m / c * (1.0 - e) * 1e6);
  // Starting in slip (v ≫ v_s) the tanh is 1 to machine precision: exact to RK4's error.
  stage.reset({0.0, 0.0}, {0.01 * 1e6, 0.0});
  run(stage, {F, 0.0}, 0.3);
  const double v0 = 0.01;
  EXPECT_NEAR(stage.velocity_um_s().x, (vinf + (v0 - vinf) * e) * 1e6, 1e-6);
  EXPECT_NEAR(stage.position_um().x, (vinf * t + (v0 - vinf) * m / c * (1.0 - e)) * 1e6, 1e-6);
}

TEST(XyStage, CoulombFrictionStopsTheStageWhereTheAnalyticSolutionDoes) {
  // m v' = −c v − F_c until rest: t_stop = (m/c) ln(1 + c v0 / F_c), and
  // x_stop = (m/c)(v0 + F_c/c)(1 − e^{−c t_stop/m}) − F_c t_stop / c. The smoothed model glides
  // on for ~m v_s/F_c once v < v_s: at most v_s² m / F_c ≈ 0.02 µm farther.
  XyStage stage = make(StageConfig{});
  const double v0 = 0.01, m = 2.0, c = 5.0, Fc = 0.3;
  stage.reset({0.0, 0.0}, {v0 * 1e6, 0.0});
  const double t_stop = m / c * std::log(1.0 + c * v0 / Fc);
  const double x_stop = m / c * (v0 + Fc / c) * (1.0 - std::exp(-c * t_stop / m)) - Fc * t_stop / c;
  run(stage, {0.0, 0.0}, 0.2);
  EXPECT_GT(0.2, 2.0 * t_stop);
  EXPECT_NEAR(stage.position_um().x, x_stop * 1e6, 0.05);
  EXPECT_LT(std::abs(stage.velocity_um_s().x), 1e-3);
  // Just before t_stop it is still moving.
  stage.reset({0.0, 0.0}, {v0 * 1e6, 0.0});
  stage.step({0.0, 0.0}, t_stop - 2e-3);
  EXPECT_GT(stage.velocity_um_s().x, 0.5 * 2e-3 * Fc / m * 1e6);
}

TEST(XyStage, AForceBelowCoulombOnlyCreepsAtTheDocumentedSpeed) {
  XyStage stage = make(StageConfig{});
  stage.reset();
  run(stage, {0.15, 0.0}, 0.05);
  // Steady state: F = F_c tanh(v / v_s) + c v ⇒ v ≈ v_s atanh(F / F_c) = 27.5 µm/s.
  EXPECT_NEAR(stage.velocity_um_s().x, 50.0 * std::atanh(0.5), 0.5);
}

TEST(XyStage, IntegrationErrorFallsAsTheFourthPowerOfTheStep) {
  auto final_error = [](double rate_hz) {
    StageConfig c = no_coulomb();
    c.integration_rate_hz = rate_hz;
    c.x.viscous_n_s_per_m = 2000.0;  // a stiff axis, so that the error is measurable
    XyStage stage = make(c);
    stage.reset({0.0, 0.0}, {1e4, 0.0});
    stage.step({0.0, 0.0}, 2e-3);
    const double a = 2000.0 / 2.0;
    return std::abs(stage.velocity_um_s().x - 1e4 * std::exp(-a * 2e-3));
  };
  const double e1 = final_error(10000.0), e2 = final_error(20000.0);
  EXPECT_GT(e1, 0.0);
  EXPECT_NEAR(e1 / e2, 16.0, 2.0) << e1 << " " << e2;
}

TEST(XyStage, ForceLimitClipsAndIsReported) {
  XyStage stage = make(no_coulomb());
  stage.reset();
  EXPECT_EQ(stage.step({100.0, -10.0}, 1e-3), StageStatus::kSaturated);
  EXPECT_EQ(stage.applied_force_n().x, 40.0);
  EXPECT_EQ(stage.applied_force_n().y, -10.0);
  EXPECT_EQ(stage.saturations(), 1U);
  EXPECT_NEAR(stage.acceleration_um_s2().x,
              (40.0 - 5.0 * stage.velocity_um_s().x * 1e-6) / 2.0 * 1e6, 1e-6);
}

TEST(XyStage, NonFiniteForceIsAppliedAsZero) {
  XyStage stage = make(StageConfig{});
  stage.reset({5.0, 5.0});
  EXPECT_EQ(stage.step({std::nan(""), 1.0}, 1e-3), StageStatus::kNonFinite);
  EXPECT_EQ(stage.applied_force_n().x, 0.0);
  EXPECT_EQ(stage.position_um().x, 5.0);
  EXPECT_EQ(stage.step({0.0, 0.0}, std::nan("")), StageStatus::kNonFinite);
}

TEST(XyStage, CrossCouplingPassesTheDocumentedFraction) {
  StageConfig c = no_coulomb();
  c.coupling = 0.1;
  XyStage stage = make(c);
  stage.reset();
  stage.step({4.0, 0.0}, 0.0);
  EXPECT_NEAR(stage.acceleration_um_s2().y, 0.1 * 4.0 / 1.0 * 1e6, 1e-9);
  EXPECT_NEAR(stage.acceleration_um_s2().x, 4.0 / 2.0 * 1e6, 1e-9);
}

TEST(XyStage, CoggingConservesEnergyWithoutFriction) {
  // m x'' = −A sin(k x + φ): E = ½ m v² − (A/k) cos(k x + φ) is constant.
  StageConfig c = no_coulomb();
  c.x.viscous_n_s_per_m = 0.0;
  c.x.cogging_n = 0.5;
  c.x.cogging_period_um = 500.0;
  c.x.cogging_phase_deg = 30.0;
  XyStage stage = make(c);
  stage.reset({0.0, 0.0}, {5000.0, 0.0});
  const double k = 2.0 * M_PI / 500e-6, phi = M_PI / 6.0, m = 2.0, A = 0.5;
  auto energy = [&] {
    const double v = stage.velocity_um_s().x * 1e-6, x = stage.position_um().x * 1e-6;
    return 0.5 * m * v * v - A / k * std::cos(k * x + phi);
  };
  const double e0 = energy();
  double min_v = 1e300, max_v = 0.0;
  for (int i = 0; i < 500; ++i) {
    stage.step({0.0, 0.0}, 1e-3);
    min_v = std::min(min_v, stage.velocity_um_s().x);
    max_v = std::max(max_v, stage.velocity_um_s().x);
    ASSERT_NEAR(energy(), e0, 1e-12 * A / k * 1e3) << i;
  }
  EXPECT_GT(max_v - min_v, 100.0);  // the ripple is there
}

TEST(XyStage, SameSeedReplaysBitIdenticallyAndAnotherSeedDiffers) {
  StageConfig c;
  c.force_noise_n = 0.05;
  c.seed = 42;
  std::printf("seed %llu\n", static_cast<unsigned long long>(c.seed));
  auto trace = [](const StageConfig& config) {
    XyStage stage = make(config);
    stage.reset({1.0, 2.0});
    std::vector<double> out;
    for (int k = 0; k < 200; ++k) {
      stage.step({std::sin(k * 0.1), std::cos(k * 0.07)}, 1e-3);
      out.push_back(stage.position_um().x);
      out.push_back(stage.position_um().y);
    }
    return out;
  };
  const auto a = trace(c), b = trace(c);
  EXPECT_EQ(a, b);
  StageConfig d = c;
  d.seed = 43;
  EXPECT_NE(trace(d), a);
}

TEST(XyStage, StepAllocatesNothing) {
  StageConfig c;
  c.force_noise_n = 0.01;
  c.x.cogging_n = 0.2;
  XyStage stage = make(c);
  stage.reset();
  testing::AllocationCounter counter;
  for (int k = 0; k < 100; ++k) {
    stage.step({1.0, -1.0}, 4e-4);
    stage.step({1.0, -1.0}, 6e-4);
  }
  EXPECT_EQ(counter.count(), 0U);
}

TEST(XyStage, TooLowAnIntegrationRateIsRejectedNamingTheKey) {
  StageConfig c;
  c.y.stick_velocity_um_s = 1.0;  // friction slope 0.3 N / 1 µm/s on 1 kg: 3e5 /s
  auto stage = XyStage::create(c);
  ASSERT_FALSE(stage);
  ASSERT_EQ(stage.error().messages().size(), 1U) << stage.error().what();
  EXPECT_NE(
      stage.error().messages()[0].find("stage.integration_rate_hz = 20000.0: must be at least"),
      std::string::npos)
      << stage.error().what();
  EXPECT_NE(stage.error().messages()[0].find("axis y"), std::string::npos);
}

}  // namespace
}  // namespace kiloservo::sim
