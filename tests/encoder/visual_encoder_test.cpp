// SPDX-License-Identifier: MIT
#include "kiloservo/encoder/visual_encoder.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include "allocation_counter.hpp"
#include "kiloservo/encoder/frame_encoder.hpp"
#include "kiloservo/sim/camera_simulator.hpp"
#include "rendered_sequence.hpp"

namespace kiloservo::encoder {
namespace {

using testing::StageSample;

calib::TelecentricCamera camera_of(const sim::SceneConfig& scene) {
  auto camera = calib::TelecentricCamera::create(sim::camera_params(scene.camera));
  EXPECT_TRUE(camera);
  return *camera;
}

struct RunResult {
  double rms_um = 0.0;
  double max_um = 0.0;  // over frames reported ok
  std::size_t ok = 0;
  std::size_t frames = 0;
  std::size_t tracked = 0;
  std::vector<EncoderStatus> statuses;
  std::vector<double> errors_um;  // |reported − truth| per frame (ok or not)
};

// Runs the frame encoder over `frames` frames; the first frame is the origin.
RunResult run(const sim::SceneConfig& scene, std::function<StageSample(double)> motion,
              std::size_t frames, FrameEncoderConfig config = {}) {
  config.encoder.pitch_x_um = scene.pattern.pitch_x_um;
  config.encoder.pitch_y_um = scene.pattern.pitch_y_um;
  auto simulator = sim::CameraSimulator::create(scene);
  EXPECT_TRUE(simulator);
  auto fe =
      FrameEncoder::create(config, camera_of(scene), scene.camera.width_px, scene.camera.height_px);
  EXPECT_TRUE(fe) << (fe ? "" : fe.error().what());
  testing::RenderedSequence sequence(*simulator, std::move(motion));
  RunResult r;
  Vec2 origin;
  double sum_sq = 0.0;
  for (std::size_t k = 0; k < frames; ++k) {
    const StageSample truth = sequence.render(k);
    if (k == 0) origin = truth.position_um;
    const EncoderStatus status = fe->step(sequence.image().view(), sequence.time(k));
    r.statuses.push_back(status);
    const double e = norm(fe->encoder().output().position_um - (truth.position_um - origin));
    r.errors_um.push_back(e);
    if (fe->track_status() == detect::TrackStatus::tracked) ++r.tracked;
    if (status == EncoderStatus::ok) {
      ++r.ok;
      sum_sq += e * e;
      r.max_um = std::max(r.max_um, e);
    }
  }
  r.frames = frames;
  r.rms_um = r.ok > 0 ? std::sqrt(sum_sq / static_cast<double>(r.ok)) : 0.0;
  return r;
}

TEST(VisualEncoder, At20MillimetresPerSecondThePositionErrorIsBelowFiveHundredthsOfAMicrometre) {
  const sim::SceneConfig scene;  // 100 µs exposure: 2 µm of motion blur
  const RunResult r = run(scene, testing::constant_velocity({3.0, 1.0}, {20000.0, 0.0}), 400);
  EXPECT_EQ(r.ok, r.frames);
  EXPECT_LE(r.rms_um, 0.05);
  EXPECT_LT(r.max_um, 0.2);
  EXPECT_GT(r.tracked, r.frames / 2);
}

TEST(VisualEncoder, At100MillimetresPerSecondItDoesNotSlip) {
  const sim::SceneConfig scene;
  const RunResult r = run(scene, testing::constant_velocity({0.0, 0.0}, {100000.0, 0.0}), 400);
  EXPECT_EQ(r.ok, r.frames);
  EXPECT_LT(r.max_um, 1.0);  // a slip is a whole pitch, 240 µm
}

TEST(VisualEncoder, DiagonalMotionAcrossRowsDoesNotSlip) {
  const sim::SceneConfig scene;
  const RunResult r = run(scene, testing::constant_velocity({0.0, 0.0}, {15000.0, 9000.0}), 400);
  EXPECT_EQ(r.ok, r.frames);
  EXPECT_LT(r.max_um, 1.0);
}

TEST(VisualEncoder, TwoPercentMissingFeaturesNeverSlipOverTenThousandFrames) {
  sim::SceneConfig scene;
  scene.pattern.missing_fraction = 0.02;
  scene.pattern.seed = 77;
  SCOPED_TRACE("pattern seed 77");
  const RunResult r = run(scene, testing::constant_velocity({0.0, 0.0}, {20000.0, 0.0}), 10000);
  EXPECT_EQ(r.ok, r.frames);
  EXPECT_LT(r.max_um, 1.0);
}

// Accelerating along y from rest at 5 m/s² through half a pitch per frame (57.5 µm/frame at
// 57.5 mm/s): the overspeed fault comes no later than the first frame that moved half a pitch,
// and no wrong position is ever reported as ok.
TEST(VisualEncoder, BeyondHalfAPitchPerFrameReportsAFaultNeverAWrongPosition) {
  const sim::SceneConfig scene;
  const double a = 5e6;  // µm/s²
  const auto motion = [a](double t) { return StageSample{{0.0, 0.5 * a * t * t}, {0.0, a * t}}; };
  const RunResult r = run(scene, motion, 30);
  bool faulted = false;
  std::size_t first_fault = r.frames;
  for (std::size_t k = 0; k < r.frames; ++k) {
    if (r.statuses[k] == EncoderStatus::ok) {
      EXPECT_FALSE(faulted) << "frame " << k << " ok after a fault";
      EXPECT_LT(r.errors_um[k], 1.0) << "frame " << k;
    } else if (!faulted) {
      faulted = true;
      first_fault = k;
      EXPECT_EQ(r.statuses[k], EncoderStatus::overspeed) << to_string(r.statuses[k]);
    }
  }
  ASSERT_TRUE(faulted);
  // No frame reached over more than half a pitch of motion from the one before was ok.
  const auto y = [a](double k) { return 0.5 * a * (k * 1e-3) * (k * 1e-3); };
  const auto k = static_cast<double>(first_fault);
  EXPECT_LE(y(k) - y(k - 1), 0.5 * 115.0 + 1e-9);
}

TEST(VisualEncoder, AJumpOfMoreThanHalfAPitchIsImplausibleMotionNotASlip) {
  const sim::SceneConfig scene;
  const auto motion = [](double t) {
    return StageSample{{t < 0.0105 ? 0.0 : 0.6 * 240.0, 0.0}, {}};
  };
  const RunResult r = run(scene, motion, 20);
  for (std::size_t k = 0; k <= 10; ++k) EXPECT_EQ(r.statuses[k], EncoderStatus::ok) << k;
  EXPECT_EQ(r.statuses[11], EncoderStatus::implausible_motion);
  for (std::size_t k = 12; k < r.frames; ++k) EXPECT_EQ(r.statuses[k], EncoderStatus::lost) << k;
}

// From exact centres: the encoder alone.
struct Lattice {
  sim::SceneConfig scene;
  calib::TelecentricCamera camera = camera_of(scene);
  std::vector<Vec2> centres(Vec2 stage_um) const {
    std::vector<Vec2> out;
    for (int i = -2; i < 6; ++i) {
      for (int j = -1; j < 2; ++j) {
        const Vec2 p{scene.pattern.offset_x_um + i * 240.0, scene.pattern.offset_y_um + j * 115.0};
        const Vec2 u = camera.to_image(p - stage_um);
        if (u.x > 40 && u.x < 579 && u.y > 13 && u.y < 62) out.push_back(u);
      }
    }
    return out;
  }
};

// The closed loop's encoder settings: control.model_error_n's default over the lighter axis.
EncoderConfig loop_config() {
  EncoderConfig config;
  config.model_error_um_s2 = 0.5e6;
  return config;
}

// An encoder that measured the stage at the origin at 0 ms and `dx_um` along x at 1 ms, told of
// the commands from 0 on (none): moving at dx_um per ms, its commanded motion to come.
std::optional<VisualEncoder> moving_encoder(const Lattice& lattice, double dx_um,
                                            const EncoderConfig& config = {}) {
  auto enc = VisualEncoder::create(config, lattice.camera);
  EXPECT_TRUE(enc);
  if (!enc) return std::nullopt;
  EXPECT_EQ(enc->step(lattice.centres({0, 0}), 0.0), EncoderStatus::ok);
  enc->set_acceleration({0.0, 0.0}, 0.0);
  EXPECT_EQ(enc->step(lattice.centres({dx_um, 0}), 0.001), EncoderStatus::ok);
  return std::move(*enc);
}

TEST(VisualEncoder, HomeSetsTheOriginAndASpuriousBlobIsAnOutlier) {
  const Lattice lattice;
  auto enc = VisualEncoder::create(EncoderConfig{}, lattice.camera);
  ASSERT_TRUE(enc);
  enc->home({1000.0, -50.0});
  ASSERT_EQ(enc->step(lattice.centres({0, 0}), 0.0), EncoderStatus::ok);
  EXPECT_NEAR(enc->output().position_um.x, 1000.0, 1e-9);
  EXPECT_NEAR(enc->output().position_um.y, -50.0, 1e-9);
  auto centres = lattice.centres({12.0, 3.0});
  centres.push_back(centres[2] + Vec2{20.0, 9.0});
  ASSERT_EQ(enc->step(centres, 0.001), EncoderStatus::ok);
  EXPECT_EQ(enc->output().outliers, 1);
  EXPECT_NEAR(enc->output().position_um.x, 1012.0, 1e-6);
  EXPECT_NEAR(enc->output().position_um.y, -47.0, 1e-6);
  EXPECT_NEAR(enc->output().velocity_um_s.x, 12000.0, 1e-3);
}

// A feature the detector got wrong (a defect, dust, a neighbour's blur at the image border) lies
// on the lattice but apart from the others: beyond 5 robust standard deviations of their spread,
// and beyond 0.05 px, it is an outlier, not a bias of the mean; within 0.05 px it counts.
TEST(VisualEncoder, ACentreInconsistentWithTheOthersIsAnOutlierNotABias) {
  const Lattice lattice;
  for (const double off_px : {0.3, 0.04}) {
    auto enc = VisualEncoder::create(EncoderConfig{}, lattice.camera);
    ASSERT_TRUE(enc);
    ASSERT_EQ(enc->step(lattice.centres({0, 0}), 0.0), EncoderStatus::ok);
    auto centres = lattice.centres({12.0, 3.0});
    ASSERT_GE(centres.size(), 8u);
    // Some detection noise across the motion (±0.005 px in y): the others' spread is not zero.
    for (std::size_t k = 0; k < centres.size(); ++k) {
      centres[k].y += k % 2 == 0 ? 0.005 : -0.005;
    }
    centres[3].x += off_px;
    ASSERT_EQ(enc->step(centres, 0.001), EncoderStatus::ok);
    const double n = static_cast<double>(centres.size());
    const double um_per_px = lattice.scene.camera.um_per_px_x;
    if (off_px > 0.05) {
      EXPECT_EQ(enc->output().outliers, 1);
      EXPECT_NEAR(enc->output().position_um.x, 12.0, 0.02 * um_per_px / n);
    } else {
      EXPECT_EQ(enc->output().outliers, 0);
      EXPECT_NEAR(enc->output().position_um.x, 12.0 - off_px * um_per_px / n, 1e-3);
    }
  }
}

TEST(VisualEncoder, FewFeaturesCoastThenFaultWhenThePredictionIsTooUncertain) {
  const Lattice lattice;
  auto enc = VisualEncoder::create(EncoderConfig{}, lattice.camera);
  ASSERT_TRUE(enc);
  ASSERT_EQ(enc->step(lattice.centres({0, 0}), 0.0), EncoderStatus::ok);
  ASSERT_EQ(enc->step(lattice.centres({10, 0}), 0.001), EncoderStatus::ok);
  const std::vector<Vec2> all = lattice.centres({20, 0});
  const std::vector<Vec2> two(all.begin(), all.begin() + 2);
  EXPECT_EQ(enc->step(two, 0.002), EncoderStatus::too_few_features);
  EXPECT_NEAR(enc->output().position_um.x, 20.0, 1e-6);  // predicted
  EXPECT_EQ(enc->step(lattice.centres({30, 0}), 0.003), EncoderStatus::ok);
  EXPECT_NEAR(enc->output().position_um.x, 30.0, 1e-6);
  EncoderStatus s = EncoderStatus::ok;
  for (int k = 4; k < 20 && s != EncoderStatus::prediction_uncertain; ++k) {
    s = enc->step(std::span<const Vec2>{}, 0.001 * k);
  }
  EXPECT_EQ(s, EncoderStatus::prediction_uncertain);
  EXPECT_TRUE(enc->faulted());
  EXPECT_EQ(enc->step(lattice.centres({200, 0}), 0.5), EncoderStatus::lost);
  enc->home();
  EXPECT_EQ(enc->step(lattice.centres({200, 0}), 0.6), EncoderStatus::ok);
}

// A braking stage (commanded −2 m/s² from t = 1 ms on) seen again after four skipped frames: with
// the commanded acceleration the prediction lands on it and the guard lets the gap pass; without
// it the same gap latches prediction_uncertain (its a_max covers any acceleration).
TEST(VisualEncoder, ACommandedAccelerationIsPredictedAcrossSkippedFrames) {
  const Lattice lattice;
  const double a = -2e6, v0 = 20000.0;  // µm/s², µm/s
  const auto x = [&](double t) {
    return v0 * t + (t > 0.001 ? 0.5 * a * (t - 0.001) * (t - 0.001) : 0.0);
  };
  for (const bool commanded : {true, false}) {
    SCOPED_TRACE(commanded ? "commanded" : "no model");
    auto enc = VisualEncoder::create(EncoderConfig{}, lattice.camera);
    ASSERT_TRUE(enc);
    ASSERT_EQ(enc->step(lattice.centres({x(0.0), 0}), 0.0), EncoderStatus::ok);
    if (commanded) enc->set_acceleration({0.0, 0.0}, 0.0);
    ASSERT_EQ(enc->step(lattice.centres({x(0.001), 0}), 0.001), EncoderStatus::ok);
    if (commanded) enc->set_acceleration({a, 0.0}, 0.001);
    // Frames at 2, 3, 4 and 5 ms lost; the one at 6 ms arrives.
    const double t = 0.006;
    const Vec2 predicted = enc->predict_um(t);
    if (commanded) {
      EXPECT_NEAR(predicted.x, x(t), 1e-6);
      EXPECT_NEAR(enc->predict_velocity_um_s(t).x, v0 + a * (t - 0.001), 1e-6);
    } else {
      EXPECT_NEAR(predicted.x, v0 * t, 1e-6);
    }
    const EncoderStatus s = enc->step(lattice.centres({x(t), 0}), t);
    if (commanded) {
      ASSERT_EQ(s, EncoderStatus::ok);
      EXPECT_NEAR(enc->output().position_um.x, x(t), 1e-6);
      // The end velocity, not the interval's mean: the known acceleration's lag removed.
      EXPECT_NEAR(enc->output().velocity_um_s.x, v0 + a * (t - 0.001), 1e-3);
    } else {
      EXPECT_EQ(s, EncoderStatus::prediction_uncertain);
    }
  }
}

// The commanded motion narrows the guard's bound, it does not remove it: a long enough gap still
// latches, and a command given for a time before the last measurement only counts from it.
TEST(VisualEncoder, WithACommandedAccelerationALongGapStillLatches) {
  const Lattice lattice;
  auto enc = moving_encoder(lattice, 5.0);  // 5000 µm/s
  ASSERT_TRUE(enc);
  enc->set_acceleration({1e6, 0.0}, 0.0005);  // counts from the measurement at 1 ms on
  EXPECT_NEAR(enc->predict_um(0.002).x, 10.0 + 0.5, 1e-6);
  // y (nothing commanded): u = ½·2e6·τ(τ + 1 ms) + 1 µm against 0.4 · 115 µm: fine at τ = 5 ms,
  // not at 7 ms. x: ½·(2e6 + 0.25·1e6)·τ(τ + 1 ms) + 1 µm against 0.4 · 240 µm.
  EXPECT_NEAR(enc->uncertainty_um(0.006).y, 0.5 * 2e6 * 0.005 * 0.006 + 1.0, 1e-9);
  EXPECT_NEAR(enc->uncertainty_um(0.006).x, 0.5 * 2.25e6 * 0.005 * 0.006 + 1.0, 1e-9);
  EXPECT_LT(enc->uncertainty_um(0.006).y, 0.4 * 115.0);
  EXPECT_GT(enc->uncertainty_um(0.008).y, 0.4 * 115.0);
  EXPECT_LT(enc->uncertainty_um(0.008).x, 0.4 * 240.0);
  EXPECT_EQ(enc->step(lattice.centres({40, 0}), 0.008), EncoderStatus::prediction_uncertain);
  EXPECT_TRUE(enc->faulted());
}

// A command sent later than planned: retime_acceleration() moves its start, and the force
// before it acts until then (the prediction is the motion as the stage got it).
TEST(VisualEncoder, ARetimedCommandActsFromItsNewTimeAndThePreviousOneUntilThen) {
  const Lattice lattice;
  auto enc = moving_encoder(lattice, 5.0);  // 5000 µm/s
  ASSERT_TRUE(enc);
  enc->set_acceleration({1e6, 0.0}, 0.0012);
  enc->set_acceleration({-2e6, 0.0}, 0.0018);
  enc->retime_acceleration(0.0025);  // the -2 m/s² went out at 2.5 ms, not 1.8 ms
  // 5 µm/ms for 3 ms, + 1 m/s² from 1.2 to 2.5 ms, then -2 m/s² from 2.5 to 4 ms.
  const double a1 = 1e6, d1 = 0.0013, a2 = -2e6, d2 = 0.0015;
  const double expected =
      5.0 + 5000.0 * 0.003 + 0.5 * a1 * d1 * d1 + a1 * d1 * d2 + 0.5 * a2 * d2 * d2;
  EXPECT_NEAR(enc->predict_um(0.004).x, expected, 1e-9);
  EXPECT_NEAR(enc->predict_velocity_um_s(0.004).x, 5000.0 + a1 * d1 + a2 * d2, 1e-6);
  // Retimed before the command it follows: that one never acted.
  enc->retime_acceleration(0.0011);
  EXPECT_NEAR(enc->predict_um(0.004).x, 5.0 + 5000.0 * 0.003 + 0.5 * a2 * 0.0029 * 0.0029, 1e-9);
}

// A brake that ends where it stops the stage (set_acceleration's for_s): the prediction has the
// stage at rest after it, however long until the next command, and keeps that end when the
// command is retimed.
TEST(VisualEncoder, ACommandedAccelerationActsForItsDurationOnly) {
  const Lattice lattice;
  auto enc = moving_encoder(lattice, 5.0);  // 5000 µm/s
  ASSERT_TRUE(enc);
  const double inf = std::numeric_limits<double>::infinity();
  enc->set_acceleration({-2e6, 1e6}, 0.0015, {0.0025, inf});  // x: to rest in 2.5 ms
  // x: 5 µm/ms for 0.5 ms, then 2.5 ms of braking to rest, then rest; y: 1 m/s² on.
  const double x_end = 5.0 + 2.5 + 0.5 * 5000.0 * 0.0025;
  EXPECT_NEAR(enc->predict_um(0.010).x, x_end, 1e-9);
  EXPECT_NEAR(enc->predict_velocity_um_s(0.010).x, 0.0, 1e-6);
  EXPECT_NEAR(enc->predict_velocity_um_s(0.010).y, 1e6 * 0.0085, 1e-6);
  EXPECT_NEAR(enc->predict_velocity_um_s(0.002).x, 5000.0 - 2e6 * 0.0005, 1e-6);
  enc->retime_acceleration(0.0020);  // out 0.5 ms later: its 2.5 ms from then
  EXPECT_NEAR(enc->predict_um(0.010).x, x_end + 2.5, 1e-9);
  EXPECT_NEAR(enc->predict_velocity_um_s(0.010).x, 0.0, 1e-6);
}

// Frames a stalled camera spread out (consecutive ids, 9 ms apart) are not frames 9 ms long: the
// overspeed judges the motion over the camera's own interval (the shortest of the last ones),
// and the long gaps are the uncertainty check's.
TEST(VisualEncoder, FramesSpreadOutByAStallAreNotOverspeed) {
  const Lattice lattice;
  auto enc = VisualEncoder::create(loop_config(), lattice.camera);
  ASSERT_TRUE(enc);
  const double v = 20000.0;  // µm/s: 180 µm in 9 ms, beyond 0.45 of the 240 µm pitch
  double t = 0.0;
  for (int k = 0; k < 20; ++k, t += 0.001) {
    enc->set_acceleration({0.0, 0.0}, t);
    ASSERT_EQ(enc->step(lattice.centres({v * t, 0.0}), t), EncoderStatus::ok) << k;
  }
  for (int k = 0; k < 2; ++k) {
    t += 0.009;
    enc->set_acceleration({0.0, 0.0}, t - 0.009);
    EXPECT_EQ(enc->step(lattice.centres({v * t, 0.0}), t), EncoderStatus::ok) << k;
    EXPECT_NEAR(enc->output().position_um.x, v * t, 1e-6);
  }
}

// The guard is per axis: braking hard along x (the wide pitch) for a gap that the y pitch would
// not allow passes while y holds still, and x latches against its own pitch.
TEST(VisualEncoder, TheUncertaintyGuardJudgesEachAxisAgainstItsOwnPitch) {
  const Lattice lattice;  // pitch 240 × 115 µm
  for (const double braking : {1e7, 2e7}) {
    auto enc = moving_encoder(lattice, 100.0);  // 100 mm/s
    ASSERT_TRUE(enc);
    enc->set_acceleration({-braking, 0.0}, 0.001);
    // The stage does what was commanded.
    const auto x = [braking](double t) {
      return 100.0 + 1e5 * (t - 0.001) - 0.5 * braking * (t - 0.001) * (t - 0.001);
    };
    const double t = braking == 1e7 ? 0.006 : 0.007;
    const double growth = 0.5 * (t - 0.001) * (t - 0.001 + 0.001);
    const Vec2 u = enc->uncertainty_um(t);
    // The brake starts at the measurement (no share in the velocity estimate): 25 % of its
    // commanded motion, braking·τ²/2.
    const double tau = t - 0.001;
    EXPECT_NEAR(u.x, 2e6 * growth + 0.25 * braking * 0.5 * tau * tau + 1.0, 1e-9);
    EXPECT_NEAR(u.y, 2e6 * growth + 1.0, 1e-9);
    EXPECT_LT(u.y, 0.4 * 115.0);
    if (braking == 1e7) {
      // x: 62.3 µm, beyond 0.4 of the y pitch but within 0.4 of its own.
      EXPECT_GT(u.x, 0.4 * 115.0);
      EXPECT_LT(u.x, 0.4 * 240.0);
      EXPECT_EQ(enc->step(lattice.centres({x(t), 0}), t), EncoderStatus::ok);
      EXPECT_NEAR(enc->output().position_um.x, x(t), 1e-6);
    } else {
      // x: 133 µm > 96 µm: latched, though y alone would pass.
      EXPECT_GT(u.x, 0.4 * 240.0);
      EXPECT_EQ(enc->step(lattice.centres({x(t), 0}), t), EncoderStatus::prediction_uncertain);
    }
  }
}

// A brake that ends where it stops the stage widens the uncertainty by 25 % of the motion it
// commanded, not by 25 % of its deceleration over the whole gap: after a 20 m/s² brake from
// 20 mm/s, a 9 ms gap stays within the x guard (the bound of the peak acceleration, 248 µm, was
// not). And the bound holds: a stage whose brake gave only 75 % of the deceleration, still
// moving at a quarter of its speed, is where the bound allows.
TEST(VisualEncoder, ABrakeThatHasEndedWidensTheUncertaintyByTheMotionItCommandedOnly) {
  const Lattice lattice;
  auto enc = moving_encoder(lattice, 20.0, loop_config());  // 20 mm/s
  ASSERT_TRUE(enc);
  const double inf = std::numeric_limits<double>::infinity();
  enc->set_acceleration({-20e6, 0.0}, 0.0015, {0.001, inf});  // to rest in 1 ms
  const double t = 0.010;
  // ½·0.5e6·τ(τ + 1 ms) + 0.25·(20e6·(1 ms)²/2 + 20 µm/ms·(10 − 2.5) ms) + 1 µm.
  const double commanded = 20e6 * 0.5e-6 + 20e6 * 1e-3 * (t - 0.0025);
  EXPECT_NEAR(enc->uncertainty_um(t).x, 0.5 * 0.5e6 * 0.009 * 0.010 + 0.25 * commanded + 1.0, 1e-9);
  EXPECT_LT(enc->uncertainty_um(t).x, 0.4 * 240.0);
  EXPECT_NEAR(enc->predict_um(t).x, 20.0 + 10.0 + 10.0, 1e-9);  // at rest from 2.5 ms
  // The weak brake: 15 m/s² for 1 ms, then 5 mm/s on: 40 µm beyond the prediction.
  const double weak = 20.0 + 10.0 + (20.0 - 0.5 * 15e6 * 1e-6) + 5000.0 * (t - 0.0025);
  EXPECT_EQ(enc->step(lattice.centres({weak, 0}), t), EncoderStatus::ok);
  EXPECT_NEAR(enc->output().position_um.x, weak, 1e-6);
}

TEST(VisualEncoder, ATimeStampThatDoesNotIncreaseIsRejected) {
  const Lattice lattice;
  auto enc = VisualEncoder::create(EncoderConfig{}, lattice.camera);
  ASSERT_TRUE(enc);
  ASSERT_EQ(enc->step(lattice.centres({0, 0}), 1.0), EncoderStatus::ok);
  EXPECT_EQ(enc->step(lattice.centres({0, 0}), 1.0), EncoderStatus::bad_time);
  EXPECT_EQ(enc->step(lattice.centres({1, 0}), 1.001), EncoderStatus::ok);
}

TEST(VisualEncoder, StepAllocatesNothing) {
  const sim::SceneConfig scene;
  auto simulator = sim::CameraSimulator::create(scene);
  ASSERT_TRUE(simulator);
  auto fe = FrameEncoder::create({}, camera_of(scene), 619, 75);
  ASSERT_TRUE(fe);
  testing::RenderedSequence sequence(*simulator, testing::constant_velocity({}, {30000.0, 1000.0}));
  for (std::uint64_t k = 0; k < 60; ++k) {
    sequence.render(k);
    testing::AllocationCounter counter;
    (void)fe->step(sequence.image().view(), sequence.time(k));
    EXPECT_EQ(counter.count(), 0u) << "frame " << k;
  }
}

TEST(VisualEncoder, EveryConfigViolationIsReported) {
  EncoderConfig c;
  c.pitch_x_um = 0;
  c.match_gate = 0.9;
  c.min_features = 0;
  c.reject_sigmas = -1.0;
  const Error e = validate(c);
  EXPECT_EQ(e.messages().size(), 4u) << e.what();
  EXPECT_NE(e.what().find("encoder: reject_sigmas = -1.0: must be in [0, 100]"), std::string::npos)
      << e.what();
  EXPECT_NE(e.what().find("encoder: pitch_x_um = 0.0: must be > 0"), std::string::npos) << e.what();
}

}  // namespace
}  // namespace kiloservo::encoder
