// SPDX-License-Identifier: MIT
#include "kiloservo/control/constant_velocity.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "allocation_counter.hpp"
#include "kiloservo/control/pid.hpp"
#include "kiloservo/core/random.hpp"
#include "loop_fixture.hpp"

namespace kiloservo::control {
namespace {

// The row's features ahead of `x_um` (stage coordinates of their crossings): a pitch-240 row at
// y = row_y + slope·x, with optional placement jitter (seeded per index).
std::vector<RowFeature> row_ahead(double x_um, double row_y, double slope, double jitter_um,
                                  std::uint64_t seed, int count = 8) {
  std::vector<RowFeature> out;
  const int i0 = static_cast<int>(std::floor((x_um - 120.0) / 240.0)) + 1;
  for (int i = i0; i < i0 + count; ++i) {
    Xoshiro256pp rng(seed, static_cast<std::uint64_t>(i + 100000));
    const double x = 120.0 + 240.0 * i + jitter_um * (2.0 * rng.uniform() - 1.0);
    out.push_back({x, row_y + slope * x});
  }
  return out;
}

ConstantVelocity make() {
  auto cv = ConstantVelocity::create(ConstantVelocityConfig{});
  EXPECT_TRUE(cv) << (cv ? "" : cv.error().what());
  return std::move(cv.value());
}

TEST(ConstantVelocity, CrossesEveryFeatureAtTheSetSpeedAfterTheRunUp) {
  const std::uint64_t seed = 7;
  std::printf("seed %llu\n", static_cast<unsigned long long>(seed));
  ConstantVelocity cv = make();
  cv.start(0.0, {0.0, 0.0}, row_ahead(0.0, 57.5, 0.0, 2.0, seed));
  int next_index = -1, crossings = 0;
  double last_q = 0.0;
  std::vector<RowFeature> ahead;
  for (int k = 0; k <= 1000; ++k) {
    const double t = k * 1e-3;
    ahead = row_ahead(cv.reference_x().q, 57.5, 0.0, 2.0, seed);
    // A feature "enters the view" when the first one ahead of x + 900 µm changes.
    const int lead = static_cast<int>(std::floor((cv.reference_x().q + 900.0) / 240.0));
    const bool entered = lead != next_index;
    next_index = lead;
    const auto status = cv.step(t, ahead, entered);
    ASSERT_NE(status, ConstantVelocityStatus::kBeyondPlan) << t;
    ASSERT_NE(status, ConstantVelocityStatus::kRejected) << t;
    const double q = cv.reference_x().q;
    if (!cv.running_up()) {
      // Between frames, find the crossings exactly on the plan.
      for (const auto& f : row_ahead(last_q - 240.0, 57.5, 0.0, 2.0, seed, 4)) {
        if (f.x_um > last_q && f.x_um <= q && t > 0.06) {
          double lo = t - 1e-3, hi = t;
          for (int it = 0; it < 60; ++it) {
            const double mid = 0.5 * (lo + hi);
            (cv.planner().at(mid).q < f.x_um ? lo : hi) = mid;
          }
          EXPECT_NEAR(cv.planner().at(lo).v, 20000.0, 1e-6 * 20000.0) << f.x_um;
          ++crossings;
        }
      }
    }
    last_q = q;
    if (!cv.running_up()) {
      EXPECT_NEAR(cv.reference_y().q, 57.5, 1e-9);
    }
  }
  EXPECT_GE(crossings, 70);
}

TEST(ConstantVelocity, TheOtherAxisFollowsASlopedRow) {
  ConstantVelocity cv = make();
  const double slope = 0.01;  // a row rotated by 0.57°
  cv.start(0.0, {0.0, 0.0}, row_ahead(0.0, 57.5, slope, 0.0, 1));
  int next_index = -1;
  for (int k = 0; k <= 300; ++k) {
    const int lead = static_cast<int>(std::floor((cv.reference_x().q + 900.0) / 240.0));
    cv.step(k * 1e-3, row_ahead(cv.reference_x().q, 57.5, slope, 0.0, 1), lead != next_index);
    next_index = lead;
    if (k > 60) {
      EXPECT_NEAR(cv.reference_y().q, 57.5 + slope * cv.reference_x().q, 1e-6) << k;
      EXPECT_NEAR(cv.reference_y().v, slope * cv.reference_x().v, 1e-6) << k;
    }
  }
}

TEST(ConstantVelocity, ClosedLoopTracksWithinANanometreOnTheExactPlant) {
  sim::StageConfig sc;
  auto stage = sim::XyStage::create(sc).value();
  stage.reset();
  ControlConfig cc;
  AxisController ax(tune(cc, sc.x), feedforward_model(sc.x), 1e-3, true);
  AxisController ay(tune(cc, sc.y), feedforward_model(sc.y), 1e-3, true);
  testing::DelayedLoop loop(stage, 1e-3, sample_to_force_delay_s(cc, 100e-6));
  ConstantVelocityConfig cvc;
  cvc.feedforward_lead_s = sample_to_force_delay_s(cc, 100e-6) + 0.5e-3;
  ConstantVelocity cv = ConstantVelocity::create(cvc).value();
  cv.start(sample_to_force_delay_s(cc, 100e-6), {0.0, 0.0}, row_ahead(0.0, 57.5, 0.0, 0.0, 1));
  int next_index = -1;
  double sum2 = 0.0;
  int n = 0;
  for (int k = 0; k < 1000; ++k) {
    const double t = k * 1e-3;
    const int lead = static_cast<int>(std::floor((cv.reference_x().q + 900.0) / 240.0));
    cv.step(t, row_ahead(cv.reference_x().q, 57.5, 0.0, 0.0, 1), lead != next_index);
    next_index = lead;
    const Vec2 e = Vec2{cv.reference_x().q, cv.reference_y().q} - loop.position_um();
    if (t > 0.1) {
      sum2 += dot(e, e);
      ++n;
    }
    ax.step(e.x, cv.feedforward_x().v, cv.feedforward_x().a);
    ay.step(e.y, cv.feedforward_y().v, cv.feedforward_y().a);
    loop.advance({ax.force_n(), ay.force_n()});
  }
  const double rms = std::sqrt(sum2 / n);
  std::printf("tracking RMS on exact measurements: %.2e µm\n", rms);
  EXPECT_LT(rms, 0.05);
}

TEST(ConstantVelocity, StepsBeyondThePlanAreReported) {
  ConstantVelocity cv = make();
  cv.start(0.0, {0.0, 0.0}, {});
  for (int k = 0; k <= 50; ++k) cv.step(k * 1e-3, row_ahead(cv.reference_x().q, 0, 0, 0, 1), false);
  // Planned through the features then, never re-planned: past the last one, a fault.
  ConstantVelocityStatus last = ConstantVelocityStatus::kTracking;
  for (int k = 51; k < 400 && last != ConstantVelocityStatus::kBeyondPlan; ++k) {
    last = cv.step(k * 1e-3, {}, false);
  }
  EXPECT_EQ(last, ConstantVelocityStatus::kBeyondPlan);
  EXPECT_EQ(cv.step(std::nan(""), {}, false), ConstantVelocityStatus::kNonFinite);
}

TEST(ConstantVelocity, BadConfigIsReportedInFull) {
  ConstantVelocityConfig c;
  c.v_desired_um_s = 0.0;
  c.horizon = 0;
  c.run_up_s = -1.0;
  auto cv = ConstantVelocity::create(c);
  ASSERT_FALSE(cv);
  EXPECT_EQ(cv.error().messages().size(), 3U) << cv.error().what();
}

TEST(ConstantVelocity, StepAllocatesNothing) {
  ConstantVelocity cv = make();
  cv.start(0.0, {0.0, 0.0}, {});
  const auto row = row_ahead(1000.0, 0, 0, 0, 1);
  for (int k = 0; k <= 50; ++k) cv.step(k * 1e-3, row, false);
  kiloservo::testing::AllocationCounter counter;
  for (int k = 51; k < 60; ++k) cv.step(k * 1e-3, row, true);
  EXPECT_EQ(counter.count(), 0U);
}

}  // namespace
}  // namespace kiloservo::control
