// SPDX-License-Identifier: MIT
// The default tuning's stability margins, computed from the sampled loop with its delay, and
// checked against the closed-loop poles and against a time-domain simulation of the real plant.
#include "kiloservo/control/loop_margins.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "loop_fixture.hpp"

namespace kiloservo::control {
namespace {

PidGains scaled(PidGains g, double k) {
  g.kp_n_per_m *= k;
  g.ki_n_per_m_s *= k;
  g.kd_n_s_per_m *= k;
  return g;
}

TEST(LoopMargins, DefaultTuningHasMarginsAtTheOneFrameDesignDelayAndTheConfiguredDelay) {
  const ControlConfig cc;
  const sim::StageConfig sc;
  const double configured = sample_to_force_delay_s(cc, 100e-6);
  for (const sim::AxisConfig* axis : {&sc.x, &sc.y}) {
    for (double delay : {cc.design_delay_s, configured}) {
      auto m = loop_margins(tune(cc, *axis), axis->mass_kg, axis->viscous_n_s_per_m, 1e-3, delay);
      ASSERT_TRUE(m) << m.error().what();
      std::printf(
          "mass %.1f kg, delay %.2f ms: crossover %.1f Hz, PM %.1f deg, GM %.1f dB at "
          "%.0f Hz, |S| peak %.1f dB, pole radius %.4f\n",
          axis->mass_kg, delay * 1e3, m->crossover_hz, m->phase_margin_deg, m->gain_margin_db,
          m->phase_crossover_hz, m->sensitivity_peak_db, m->max_pole_radius);
      EXPECT_NEAR(m->crossover_hz, 30.0, 3.0);
      EXPECT_GE(m->phase_margin_deg, 40.0);
      EXPECT_GE(m->gain_margin_db, 8.0);
      EXPECT_LE(m->sensitivity_peak_db, 6.0);
      EXPECT_TRUE(m->stable());
    }
  }
}

TEST(LoopMargins, MoreDelayCostsPhaseAtTheRateOfTheCrossover) {
  const ControlConfig cc;
  const sim::AxisConfig axis{2.0, 5.0, 0.3, 40.0};
  const auto a = loop_margins(tune(cc, axis), 2.0, 5.0, 1e-3, 0.5e-3).value();
  const auto b = loop_margins(tune(cc, axis), 2.0, 5.0, 1e-3, 1.0e-3).value();
  // 0.5 ms more delay at ~30 Hz: 360 · 30 · 0.5e-3 ≈ 5.4° less (the crossover moves a little).
  EXPECT_NEAR(a.phase_margin_deg - b.phase_margin_deg, 360.0 * b.crossover_hz * 0.5e-3, 1.0);
}

TEST(LoopMargins, TheGainMarginIsWhereThePolesLeaveTheUnitCircle) {
  const ControlConfig cc;
  const sim::AxisConfig axis{2.0, 5.0, 0.3, 40.0};
  const PidGains g = tune(cc, axis);
  const auto m = loop_margins(g, 2.0, 5.0, 1e-3, 1e-3).value();
  const double k = std::pow(10.0, m.gain_margin_db / 20.0);
  EXPECT_TRUE(loop_margins(scaled(g, 0.97 * k), 2.0, 5.0, 1e-3, 1e-3)->stable());
  EXPECT_FALSE(loop_margins(scaled(g, 1.03 * k), 2.0, 5.0, 1e-3, 1e-3)->stable());
}

// The real (nonlinear) plant and the real controller: a 1 µm offset decays at the default
// gains and grows beyond the gain margin.
double residual_after(double gain_factor) {
  sim::StageConfig sc;
  sc.x.coulomb_n = 0.0;  // the linear plant the margins are for
  auto stage = sim::XyStage::create(sc).value();
  stage.reset({1.0, 0.0});
  const ControlConfig cc;
  AxisController pid(scaled(tune(cc, sc.x), gain_factor), feedforward_model(sc.x), 1e-3, false);
  testing::DelayedLoop loop(stage, 1e-3, 1e-3 - 1e-9);
  double late = 0.0;
  for (int k = 0; k < 600; ++k) {
    pid.step(-loop.position_um().x, 0.0, 0.0);
    loop.advance({pid.force_n(), 0.0});
    if (k >= 500) late = std::max(late, std::abs(loop.position_um().x));
  }
  return late;
}

TEST(LoopMargins, TimeDomainSimulationAgreesWithTheMargins) {
  const ControlConfig cc;
  const sim::AxisConfig axis{2.0, 5.0, 0.3, 40.0};
  const auto m = loop_margins(tune(cc, axis), 2.0, 5.0, 1e-3, 1e-3).value();
  const double k = std::pow(10.0, m.gain_margin_db / 20.0);
  EXPECT_LT(residual_after(1.0), 1e-3);
  EXPECT_GT(residual_after(1.15 * k), 1.0);
}

TEST(LoopMargins, BadArgumentsAreReportedTogether) {
  auto m = loop_margins(PidGains{}, -1.0, 5.0, 0.0, 1e-3);
  ASSERT_FALSE(m);
  EXPECT_EQ(m.error().messages().size(), 4U) << m.error().what();
  EXPECT_EQ(m.error().messages()[0], "loop margins: mass_kg = -1.0: must be positive");
}

}  // namespace
}  // namespace kiloservo::control
