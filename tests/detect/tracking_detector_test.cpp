// SPDX-License-Identifier: MIT
#include "kiloservo/detect/tracking_detector.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "allocation_counter.hpp"
#include "kiloservo/calib/telecentric_camera.hpp"
#include "kiloservo/sim/camera_simulator.hpp"

namespace kiloservo::detect {
namespace {

// Tracked and full-frame centres of the same frames of a moving stage; shifts from the truth.
// `border_extras`: whether a tracked feature the full detection lacks may appear at the border.
// `missing`: the fraction of the pattern's features absent (defects). `rotation_deg`: the
// camera's; the lattice vectors and the shifts come from its model, as FrameEncoder has them.
void expect_the_same_centres_as_full_detection(int width, int height, int max_different,
                                               bool border_extras, double missing = 0.0,
                                               double rotation_deg = 0.0, int frames = 200) {
  sim::SceneConfig scene;
  scene.pattern.missing_fraction = missing;
  scene.camera.width_px = width;
  scene.camera.height_px = height;
  scene.camera.rotation_deg = rotation_deg;
  auto simulator = sim::CameraSimulator::create(scene);
  ASSERT_TRUE(simulator);
  Image image(simulator->width(), simulator->height());
  auto camera = calib::TelecentricCamera::create(sim::camera_params(scene.camera));
  ASSERT_TRUE(camera);
  const calib::Mat2& a = camera->product_to_image();
  TrackingConfig config;
  config.lattice_x_px = a * Vec2{scene.pattern.pitch_x_um, 0.0};
  config.lattice_y_px = a * Vec2{0.0, scene.pattern.pitch_y_um};
  TrackingWorkspace ws(config, image.width(), image.height());
  DetectorWorkspace full(config.detector, image.width(), image.height());
  const Vec2 v_um_s{20000.0, 3000.0};
  double sum_sq = 0.0, worst = 0.0, truth_sq = 0.0;
  int n = 0, tracked = 0, entering = 0, different = 0;
  for (int k = 0; k < frames; ++k) {
    const Vec2 stage = 1e-3 * k * v_um_s;
    ASSERT_EQ(simulator->render(stage, v_um_s, static_cast<std::uint64_t>(k), image.view()),
              sim::RenderStatus::ok);
    const Vec2 shift = k == 0 ? Vec2{} : -1e-3 * (a * v_um_s);
    const std::uint64_t entered_before = ws.entered_features();
    const TrackStatus status = track(image.view(), shift, config, ws);
    ASSERT_NE(status, TrackStatus::detect_failed);
    tracked += status == TrackStatus::tracked;
    // A feature entering: detected in a view around its site, or by a full detection.
    entering += ws.fallback_reason() == FallbackReason::feature_entering ||
                ws.entered_features() > entered_before;
    ASSERT_EQ(detect(image.view(), config.detector, full), DetectStatus::ok);
    for (const Feature& f : ws.features()) {
      double best = 1e9;
      for (const Feature& g : full.features())
        best = std::min(best, norm(f.centre_px - g.centre_px));
      if (best >= 0.5) {
        // Only at the border (see the header): a feature entering or leaving that the full
        // detection takes for incomplete, its box within 2 px of the image's edge.
        const Box& b = f.box;
        const bool at_border = b.x <= 2 || b.y <= 2 || b.x + b.width >= image.width() - 3 ||
                               b.y + b.height >= image.height() - 3;
        ASSERT_TRUE(border_extras && at_border)
            << "frame " << k << ": a tracked feature the full detection lacks";
        continue;
      }
      sum_sq += best * best;
      worst = std::max(worst, best);
      double to_truth = 1e9;
      for (const auto& t : simulator->truth())
        to_truth = std::min(to_truth, norm(f.centre_px - t.centre_px));
      truth_sq += to_truth * to_truth;
      ++n;
    }
    // The sets differ only for a frame or two while a row enters or leaves.
    if (ws.features().size() != full.features().size()) {
      ++different;
      std::printf("frame %d: %zu tracked, %zu by full detection\n", k, ws.features().size(),
                  full.features().size());
    }
  }
  EXPECT_LE(different, max_different);
  const double rms = std::sqrt(sum_sq / n);
  EXPECT_LT(rms, 0.01);
  EXPECT_LT(worst, 0.05);
  EXPECT_LT(std::sqrt(truth_sq / n), 0.04);
  EXPECT_GT(tracked, 3 * frames / 4);
  EXPECT_GT(entering, 0);
  EXPECT_GT(ws.entered_features(), 0u);  // without a full detection
}

TEST(TrackingDetector, GivesTheSameCentresAsFullDetection) {
  expect_the_same_centres_as_full_detection(619, 75, 5, /*border_extras=*/false);
}

// A VGA frame: about 90 tracks, looked up in the grid of cells rather than scanned.
TEST(TrackingDetector, GivesTheSameCentresAsFullDetectionOnAVgaFrame) {
  expect_the_same_centres_as_full_detection(640, 480, 5, /*border_extras=*/true);
}

// A camera turned by 12°, beyond the ±5° the issue asks for (feature_detector.hpp): the tracks
// follow the turned lattice and the centres are the full detection's, frame after frame. Before,
// a track left only when its unturned box (w/2, h/2 about its centre) reached the border, and
// features cut by it were kept in every frame; with the turned box, the features entering at the
// strip's short sides, whose lattice neighbours had all left through its long ones, were not
// found: the sets differed in 80 of the 100 frames.
TEST(TrackingDetector, GivesTheSameCentresAsFullDetectionWithATurnedCamera) {
  expect_the_same_centres_as_full_detection(619, 75, 5, /*border_extras=*/false, 0.0, 12.0, 100);
}

// 15 % of the features missing (defects). A feature entering is first sought where its
// neighbour's lines, moved by a lattice vector, predict it: where a defect left no feature, that
// refit must fail rather than make one up. And a feature beyond a defect, with no track next to
// it, enters from the track on the defect's other side (before: 72 of 200 frames lacked one).
TEST(TrackingDetector, FeaturesBeyondADefectEnterAndNoneIsMadeUpAtIt) {
  expect_the_same_centres_as_full_detection(619, 75, 5, /*border_extras=*/false, 0.15);
}

TEST(TrackingDetector, AWrongPredictionFallsBackToAFullDetection) {
  const sim::SceneConfig scene;
  auto simulator = sim::CameraSimulator::create(scene);
  ASSERT_TRUE(simulator);
  Image image(simulator->width(), simulator->height());
  TrackingConfig config;
  TrackingWorkspace ws(config, image.width(), image.height());
  ASSERT_EQ(simulator->render({}, {}, 0, image.view()), sim::RenderStatus::ok);
  EXPECT_EQ(track(image.view(), {}, config, ws), TrackStatus::full_detection);
  ASSERT_EQ(simulator->render({6.0, 0.0}, {}, 1, image.view()), sim::RenderStatus::ok);
  EXPECT_EQ(track(image.view(), {-2.0 / 3.08, 0.0}, config, ws), TrackStatus::tracked);
  ASSERT_EQ(simulator->render({18.0, 0.0}, {}, 2, image.view()), sim::RenderStatus::ok);
  // Predicted +2 px, actual −3.9 px.
  EXPECT_EQ(track(image.view(), {2.0, 0.0}, config, ws), TrackStatus::full_detection);
  EXPECT_NE(ws.fallback_reason(), FallbackReason::none);
  EXPECT_EQ(ws.features().size(), simulator->truth().size());
}

TEST(TrackingDetector, TrackingAllocatesNothing) {
  const sim::SceneConfig scene;
  auto simulator = sim::CameraSimulator::create(scene);
  ASSERT_TRUE(simulator);
  Image image(simulator->width(), simulator->height());
  TrackingConfig config;
  TrackingWorkspace ws(config, image.width(), image.height());
  for (int k = 0; k < 40; ++k) {
    ASSERT_EQ(simulator->render({20.0 * k, 0.0}, {}, static_cast<std::uint64_t>(k), image.view()),
              sim::RenderStatus::ok);
    testing::AllocationCounter counter;
    (void)track(image.view(), {k == 0 ? 0.0 : -20.0 / 3.08, 0.0}, config, ws);
    EXPECT_EQ(counter.count(), 0u);
  }
}

TEST(TrackingDetector, ConfigViolationsAreReported) {
  TrackingConfig config;
  config.max_shift_error_px = 0;
  config.lattice_y_px = config.lattice_x_px;
  const Error e = validate(config);
  EXPECT_EQ(e.messages().size(), 2u) << e.what();
}

}  // namespace
}  // namespace kiloservo::detect
