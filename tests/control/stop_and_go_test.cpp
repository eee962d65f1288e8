// SPDX-License-Identifier: MIT
#include "kiloservo/control/stop_and_go.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "allocation_counter.hpp"
#include "kiloservo/control/pid.hpp"
#include "loop_fixture.hpp"
#include "synthetic_view.hpp"

namespace kiloservo::control {
namespace {

struct StepRun {
  std::vector<double> final_error_um;  // |stage − where the target is centred| at each step end
  std::vector<double> settle_ms;       // per step: last time outside ±0.5 µm, from the step start
  int faults = 0;
};

// Closed loop on exact feature positions: the plant, the delay and the image-based law.
StepRun run_stop_and_go(double calibration_scale, double duration_s, double max_step_s = 0.5,
                        double correct_after_s = ControlConfig{}.correct_after_s) {
  const testing::SyntheticView view;
  sim::StageConfig sc;
  auto stage = sim::XyStage::create(sc).value();
  stage.reset();
  ControlConfig cc;
  cc.calibration_scale = calibration_scale;
  cc.max_step_s = max_step_s;
  cc.correct_after_s = correct_after_s;
  auto sg = StopAndGo::create(stop_and_go_config(cc, view.camera.params(), 1e-3, 100e-6)).value();
  AxisController ax(tune(cc, sc.x), feedforward_model(sc.x), 1e-3, true);
  AxisController ay(tune(cc, sc.y), feedforward_model(sc.y), 1e-3, true);
  testing::DelayedLoop loop(stage, 1e-3, sample_to_force_delay_s(cc, 100e-6));
  StepRun run;
  Vec2 target_stage{};
  double step_start = 0.0, last_out = 0.0;
  std::uint64_t steps = 0;
  const int frames = static_cast<int>(duration_s * 1000.0);
  for (int k = 0; k < frames; ++k) {
    const double t = k * 1e-3;
    const auto features = view.features(loop.position_um());
    const auto status = sg.step(t, features);
    if (is_fault(status)) {
      if (run.faults == 0) std::printf("fault at %.3f s: %s\n", t, to_string(status));
      ++run.faults;
      loop.advance({});
      continue;
    }
    if (sg.steps() != steps) {  // a new step: where the stage must end (exact truth)
      if (steps > 0) run.settle_ms.push_back((last_out - step_start) * 1e3);
      steps = sg.steps();
      step_start = t;
      last_out = t;
      const Vec2 p = sg.target_px();
      target_stage =
          loop.position_um() + view.camera.image_to_product() * (p - sg.config().centre_px);
    }
    const double err = norm(loop.position_um() - target_stage);
    if (err > 0.5) last_out = t;
    if (status == StopAndGoStatus::kStepDone) run.final_error_um.push_back(err);
    ax.step(sg.error_um().x, sg.v_ref_um_s().x, sg.a_ref_um_s2().x);
    ay.step(sg.error_um().y, sg.v_ref_um_s().y, sg.a_ref_um_s2().y);
    loop.advance({ax.force_n(), ay.force_n()});
  }
  return run;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

TEST(StopAndGo, StepsFromFeatureToFeatureAndSettlesAtEach) {
  const StepRun run = run_stop_and_go(1.0, 0.6);
  EXPECT_EQ(run.faults, 0);
  ASSERT_GE(run.final_error_um.size(), 10U);
  for (double e : run.final_error_um) EXPECT_LT(e, 0.5);
  std::printf("exact calibration: %zu steps, settle median %.1f ms\n", run.final_error_um.size(),
              median(run.settle_ms));
  EXPECT_LT(median(run.settle_ms), 30.0);
}

TEST(StopAndGo, ConvergesWithACalibrationFivePercentOffInScale) {
  for (double scale : {0.95, 1.05}) {
    // The feed-forward is 5 % off, so a move ends a few µm off, where Coulomb friction holds the
    // stage: a correction move takes it the rest of the way (see stop_and_go.hpp).
    const StepRun run = run_stop_and_go(scale, 3.0);
    EXPECT_EQ(run.faults, 0) << scale;
    ASSERT_GE(run.final_error_um.size(), 20U) << scale;
    // Each feature still ends at the image centre: the error is measured in the image, and is
    // judged settled in the controller's (wrong) µm, so the true tolerance is 0.5 µm / scale.
    for (double e : run.final_error_um) EXPECT_LT(e, 0.5 / scale) << scale;
    std::printf("scale %.2f: %zu steps, settle median %.1f ms\n", scale, run.final_error_um.size(),
                median(run.settle_ms));
    EXPECT_LT(median(run.settle_ms), 100.0) << scale;
    // Without the correction moves the integral alone creeps the last micrometres off against
    // the friction (given 2 s a step not to time out): 129 and 164 ms against 66 ms.
    const StepRun creep = run_stop_and_go(scale, 3.0, 2.0, 100.0);
    EXPECT_EQ(creep.faults, 0) << scale;
    std::printf("  without correction moves: %zu steps, settle median %.1f ms\n",
                creep.final_error_um.size(), median(creep.settle_ms));
    EXPECT_GT(median(creep.settle_ms), 1.5 * median(run.settle_ms)) << scale;
  }
}

// The first step, begun from the origin at t = 0: when its move ends, and the stage position
// that centres its target.
struct FirstMove {
  FirstMove(const testing::SyntheticView& view, const ControlConfig& cc)
      : sg(StopAndGo::create(stop_and_go_config(cc, view.camera.params(), 1e-3, 100e-6)).value()) {
    moving = sg.step(0.0, view.features({0.0, 0.0}), {0.0, 0.0}) == StopAndGoStatus::kMoving;
    end_s = sg.step_start_s() + sg.move_duration_s();
    target_um = view.camera.image_to_product() * (sg.target_px() - sg.config().centre_px);
  }
  StopAndGo sg;
  bool moving = false;
  double end_s = 0.0;
  Vec2 target_um;

  // Steps on from t = 1 ms with the stage at `at(t)` until a correction move begins after the move
  // (or 0.2 s): the status last returned and its time `t`, and from when it was settling.
  template <class At>
  StopAndGoStatus until_correction(const testing::SyntheticView& view, At at, double& t,
                                   double& settling_from) {
    settling_from = -1.0;
    StopAndGoStatus s = StopAndGoStatus::kMoving;
    for (t = 1e-3; t < 0.2; t += 1e-3) {
      const Vec2 p = at(t);
      s = sg.step(t, view.features(p), p);
      if (s == StopAndGoStatus::kSettling && settling_from < 0.0) settling_from = t;
      if (s == StopAndGoStatus::kMoving && settling_from >= 0.0) break;
    }
    return s;
  }
};

// A stage held short of the centre after the move (friction against a small error): once the
// error has stayed put beyond the tolerance for correct_after_s, a new move from where the target
// is, in the direction of the rest; the step ends when it is centred. A stage still on its way
// (back from an overshoot) gets none.
TEST(StopAndGo, AStageHeldOffTheCentreAfterTheMoveGetsACorrectionMove) {
  const testing::SyntheticView view;
  const ControlConfig cc;
  FirstMove first(view, cc);
  ASSERT_TRUE(first.moving);
  StopAndGo& sg = first.sg;
  const double end = first.end_s;
  const Vec2 target_um = first.target_um;
  auto moving = sg;
  // Coming back from a 20 µm overshoot at 0.5 µm a frame for 40 ms: no correction.
  for (double t = 1e-3; t < end + 0.04; t += 1e-3) {
    const double back = t > end ? 20.0 - 0.5e3 * (t - end) : 20.0;
    const Vec2 at = target_um + Vec2{back, 0.0};
    const StopAndGoStatus s = moving.step(t, view.features(at), at);
    if (t > end) {
      ASSERT_EQ(s, StopAndGoStatus::kSettling) << t;
    }
  }
  EXPECT_EQ(moving.corrections(), 0U);
  // Held 2 µm short from the move's end on: the correction when the error has stayed put for
  // correct_after_s.
  const Vec2 held = target_um - Vec2{2.0, 0.0};
  double t = 0.0, settling_from = 0.0;
  StopAndGoStatus s = first.until_correction(
      view, [&](double) { return held; }, t, settling_from);
  ASSERT_EQ(s, StopAndGoStatus::kMoving);
  EXPECT_NEAR(t - settling_from, cc.correct_after_s, 1.5e-3);
  EXPECT_EQ(sg.corrections(), 1U);
  EXPECT_EQ(sg.steps(), 1U);             // the same step
  EXPECT_LT(norm(sg.error_um()), 1e-6);  // from where the stage is
  EXPECT_GT(sg.v_ref_um_s().x, 0.0);     // towards the rest of the way
  EXPECT_NEAR(sg.v_ref_um_s().y, 0.0, 1e-6);
  // Centred after the correction: settled, and the step done after the dwell.
  for (int k = 0; k < 30 && s != StopAndGoStatus::kStepDone; ++k) {
    t += 1e-3;
    s = sg.step(t, view.features(target_um), target_um);
  }
  EXPECT_EQ(s, StopAndGoStatus::kStepDone);
  EXPECT_EQ(sg.corrections(), 1U);
}

// Creeping back from a 20 µm overshoot at 0.05 µm a frame (friction nearly holding the stage: it
// would take 0.4 s): a correction move once a window of correct_after_s has brought it closer by
// less than it is still off — the first window after the move's end.
TEST(StopAndGo, AStageCreepingBackTooSlowlyGetsACorrectionMove) {
  const testing::SyntheticView view;
  const ControlConfig cc;
  FirstMove first(view, cc);
  ASSERT_TRUE(first.moving);
  const auto creeping = [&first](double t) {
    const double back = t > first.end_s ? 20.0 - 0.05e3 * (t - first.end_s) : 20.0;
    return first.target_um + Vec2{back, 0.0};
  };
  double t = 0.0, settling_from = 0.0;
  const StopAndGoStatus s = first.until_correction(view, creeping, t, settling_from);
  ASSERT_EQ(s, StopAndGoStatus::kMoving);
  EXPECT_NEAR(t - settling_from, cc.correct_after_s, 1.5e-3);
  EXPECT_EQ(first.sg.corrections(), 1U);
  EXPECT_LT(norm(first.sg.error_um()), 1e-6);  // from where the stage is
  EXPECT_LT(first.sg.v_ref_um_s().x, 0.0);     // back towards the centre
}

TEST(StopAndGo, TheFirstStepTakesTheNearestFeatureAheadInTheRowNearestTheCentre) {
  const testing::SyntheticView view;
  auto sg =
      StopAndGo::create(stop_and_go_config(ControlConfig{}, view.camera.params(), 1e-3, 100e-6))
          .value();
  const auto features = view.features({0.0, 0.0});
  ASSERT_EQ(sg.step(0.0, features), StopAndGoStatus::kMoving);
  // At stage 0 the centre is half a pitch from the features: the one ahead is 120 µm to the
  // right of the centre (the image moves left as the stage moves right).
  const Vec2 c = sg.config().centre_px;
  EXPECT_NEAR(sg.target_px().x - c.x, 120.0 / 3.08, 1e-9);
  EXPECT_NEAR(std::abs(sg.target_px().y - c.y), 57.5 / 3.08, 1e-9);
  EXPECT_EQ(sg.steps(), 1U);
}

// Frames that did not come while the stage moved on (a stall): the target has moved farther than
// the gate, and is still found where the stage's measured displacement puts it.
TEST(StopAndGo, TheTargetIsFollowedThroughTheMeasuredDisplacement) {
  const testing::SyntheticView view;
  auto sg =
      StopAndGo::create(stop_and_go_config(ControlConfig{}, view.camera.params(), 1e-3, 100e-6))
          .value();
  ASSERT_EQ(sg.step(0.0, view.features({0.0, 0.0}), {0.0, 0.0}), StopAndGoStatus::kMoving);
  const Vec2 first = sg.target_px();
  // 60 µm along x: the features move 19.5 px, beyond the gate (0.4 of a 71 px width, 28 px,
  // would pass; a feature's own neighbour is 78 px away): with the displacement, the same one.
  const Vec2 moved{60.0, 0.0};
  ASSERT_EQ(sg.step(5e-3, view.features(moved), moved), StopAndGoStatus::kMoving);
  EXPECT_NEAR(sg.target_px().x, first.x - 60.0 / 3.08, 1e-9);
  // 130 µm further without the displacement: the expected place is empty, the target is lost;
  // with it, found.
  auto blind = sg;
  const Vec2 far{190.0, 0.0};
  EXPECT_EQ(blind.step(10e-3, view.features(far)), StopAndGoStatus::kLostTarget);
  ASSERT_EQ(sg.step(10e-3, view.features(far), far), StopAndGoStatus::kMoving);
  EXPECT_NEAR(sg.target_px().x, first.x - 190.0 / 3.08, 1e-9);
}

// A frame without a measurement during a move: the same references as the frame would have
// given, the target where the predicted position puts it; settling, nothing (the force is held).
TEST(StopAndGo, AFrameWithoutAMeasurementContinuesTheMoveOnThePrediction) {
  const testing::SyntheticView view;
  auto sg =
      StopAndGo::create(stop_and_go_config(ControlConfig{}, view.camera.params(), 1e-3, 100e-6))
          .value();
  ASSERT_EQ(sg.step(0.0, view.features({0.0, 0.0}), {0.0, 0.0}), StopAndGoStatus::kMoving);
  auto measured = sg;
  const Vec2 at{3.0, 0.5};
  ASSERT_EQ(measured.step(2e-3, view.features(at), at), StopAndGoStatus::kMoving);
  ASSERT_EQ(sg.predict(2e-3, at), StopAndGoStatus::kMoving);
  EXPECT_NEAR(norm(sg.error_um() - measured.error_um()), 0.0, 1e-9);
  EXPECT_NEAR(norm(sg.v_ref_um_s() - measured.v_ref_um_s()), 0.0, 1e-9);
  EXPECT_NEAR(norm(sg.a_ref_um_s2() - measured.a_ref_um_s2()), 0.0, 1e-6);
  EXPECT_GT(norm(sg.a_ref_um_s2()), 1e5);                      // accelerating
  EXPECT_EQ(sg.predict(1.0, at), StopAndGoStatus::kSettling);  // long after the move
  EXPECT_EQ(sg.predict(3e-3, {std::nan(""), 0.0}), StopAndGoStatus::kNonFinite);
}

TEST(StopAndGo, ALostTargetIsAFault) {
  const testing::SyntheticView view;
  auto sg =
      StopAndGo::create(stop_and_go_config(ControlConfig{}, view.camera.params(), 1e-3, 100e-6))
          .value();
  ASSERT_EQ(sg.step(0.0, view.features({0.0, 0.0})), StopAndGoStatus::kMoving);
  EXPECT_EQ(sg.step(1e-3, {}), StopAndGoStatus::kLostTarget);
  EXPECT_TRUE(is_fault(StopAndGoStatus::kLostTarget));
  EXPECT_EQ(sg.step(std::nan(""), {}), StopAndGoStatus::kNonFinite);
  sg.reset();
  EXPECT_EQ(sg.step(0.0, {}), StopAndGoStatus::kNoTarget);
}

TEST(StopAndGo, BadConfigIsReportedInFull) {
  StopAndGoConfig c;
  c.stage_um_per_px = {0.0, 0.0, 0.0, 0.0};
  c.direction = 2;
  c.dwell_s = -1.0;
  c.correct_after_s = 0.0;
  auto sg = StopAndGo::create(c);
  ASSERT_FALSE(sg);
  EXPECT_EQ(sg.error().messages().size(), 4U) << sg.error().what();
}

TEST(StopAndGo, StepAllocatesNothing) {
  const testing::SyntheticView view;
  auto sg =
      StopAndGo::create(stop_and_go_config(ControlConfig{}, view.camera.params(), 1e-3, 100e-6))
          .value();
  const auto features = view.features({0.0, 0.0});
  kiloservo::testing::AllocationCounter counter;
  for (int k = 0; k < 100; ++k) sg.step(k * 1e-3, features);
  EXPECT_EQ(counter.count(), 0U);
}

}  // namespace
}  // namespace kiloservo::control
