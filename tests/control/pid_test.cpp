// SPDX-License-Identifier: MIT
#include "kiloservo/control/pid.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "allocation_counter.hpp"
#include "loop_fixture.hpp"

namespace kiloservo::control {
namespace {

TEST(Pid, TuneFollowsTheDocumentedLoopShape) {
  ControlConfig c;
  sim::AxisConfig axis{2.0, 5.0, 0.3, 40.0};
  const PidGains g = tune(c, axis);
  const double wc = 2.0 * std::numbers::pi * 30.0;
  EXPECT_NEAR(g.kp_n_per_m, 2.0 * wc * wc / std::sqrt(10.0), 1e-9);
  EXPECT_NEAR(g.kp_n_per_m / g.kd_n_s_per_m, wc / 3.0, 1e-9);
  EXPECT_NEAR(g.ki_n_per_m_s / g.kp_n_per_m, wc / 10.0, 1e-9);
  EXPECT_NEAR(g.filter_rad_s, 8.0 * wc, 1e-9);
  EXPECT_EQ(g.force_limit_n, 40.0);
  // Mass-scaled: the 1 kg axis gets half the gains.
  const PidGains gy = tune(c, sim::AxisConfig{1.0, 5.0, 0.3, 40.0});
  EXPECT_NEAR(gy.kp_n_per_m * 2.0, g.kp_n_per_m, 1e-9);
}

TEST(Pid, FeedForwardIsTheNominalPlantsForce) {
  AxisController pid(PidGains{}, FeedForwardModel{2.0, 5.0, 0.3, 50.0}, 1e-3, true);
  EXPECT_NEAR(pid.feedforward(0.02, 1.5), 2.0 * 1.5 + 5.0 * 0.02 + 0.3 * std::tanh(400.0), 1e-12);
  EXPECT_NEAR(pid.feedforward(0.0, 0.0), 0.0, 1e-15);
}

TEST(Pid, WithFeedForwardARampIsTrackedWithinNanometres) {
  // Perfect model, no noise: the PID has nothing to correct once the ramp runs.
  sim::StageConfig sc;
  auto stage = sim::XyStage::create(sc).value();
  stage.reset({0.0, 0.0}, {20000.0, 0.0});
  ControlConfig cc;
  AxisController pid(tune(cc, sc.x), feedforward_model(sc.x), 1e-3, true);
  testing::DelayedLoop loop(stage, 1e-3, 0.8e-3);
  loop.prime({pid.feedforward(0.02, 0.0), 0.0});
  double max_err = 0.0;
  for (int k = 0; k < 300; ++k) {
    const double t = k * 1e-3;
    const double err = 20000.0 * t - loop.position_um().x;
    if (k > 5) max_err = std::max(max_err, std::abs(err));
    pid.step(err, 20000.0, 0.0);
    loop.advance({pid.force_n(), 0.0});
  }
  EXPECT_LT(max_err, 0.01);
}

TEST(Pid, BackCalculationUnwindsWithinAFewTrackingTimesAfterSaturation) {
  // 100 ms of an error the output cannot follow (saturated), then none: without anti-windup the
  // integral holds the output at the limit for seconds, with back-calculation briefly.
  auto frames_saturated_after = [](double tracking_time_s) {
    PidGains g = tune(ControlConfig{}, sim::AxisConfig{2.0, 5.0, 0.3, 40.0});
    if (tracking_time_s > 0.0) g.tracking_time_s = tracking_time_s;
    AxisController pid(g, FeedForwardModel{}, 1e-3, false);
    for (int k = 0; k < 100; ++k) EXPECT_EQ(pid.step(5000.0, 0.0, 0.0), AxisStatus::kSaturated);
    int frames = 0;
    while (frames < 100000 && pid.step(0.0, 0.0, 0.0) == AxisStatus::kSaturated) ++frames;
    return frames;
  };
  const int with = frames_saturated_after(0.0), without = frames_saturated_after(1e9);
  const double tt_ms = tune(ControlConfig{}, sim::AxisConfig{}).tracking_time_s * 1e3;
  std::printf(
      "saturated after the error vanished: %d frames with back-calculation (T_t %.0f "
      "ms), %d without\n",
      with, tt_ms, without);
  EXPECT_LT(with, 5.0 * tt_ms);
  EXPECT_GT(without, 20 * with + 100);
}

TEST(Pid, NonFiniteInputGivesZeroForceAndKeepsTheState) {
  AxisController pid(tune(ControlConfig{}, sim::AxisConfig{}), FeedForwardModel{}, 1e-3, true);
  pid.step(1.0, 0.0, 0.0);
  const double integral = pid.integral_n();
  EXPECT_EQ(pid.step(std::nan(""), 0.0, 0.0), AxisStatus::kNonFinite);
  EXPECT_EQ(pid.force_n(), 0.0);
  EXPECT_EQ(pid.integral_n(), integral);
  EXPECT_EQ(pid.step(0.0, INFINITY, 0.0), AxisStatus::kNonFinite);
}

TEST(Pid, StepAllocatesNothing) {
  AxisController pid(tune(ControlConfig{}, sim::AxisConfig{}), FeedForwardModel{1, 5, 0.3, 50},
                     1e-3, true);
  kiloservo::testing::AllocationCounter counter;
  for (int k = 0; k < 1000; ++k) pid.step(std::sin(k * 0.01), 100.0, 1.0);
  EXPECT_EQ(counter.count(), 0U);
}

}  // namespace
}  // namespace kiloservo::control
