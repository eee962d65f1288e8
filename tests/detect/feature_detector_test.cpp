// SPDX-License-Identifier: MIT
#include "kiloservo/detect/feature_detector.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>
#include <vector>

#include "allocation_counter.hpp"
#include "kiloservo/core/random.hpp"
#include "kiloservo/sim/camera_simulator.hpp"

namespace kiloservo::detect {
namespace {

struct Rendered {
  Image image;
  std::vector<sim::FeatureTruth> truth;
};

Rendered render(const sim::SceneConfig& scene, Vec2 stage_um = {}, std::uint64_t frame = 0) {
  auto simulator = sim::CameraSimulator::create(scene);
  EXPECT_TRUE(simulator) << (simulator ? "" : simulator.error().what());
  Rendered r{Image(simulator->width(), simulator->height()), {}};
  EXPECT_EQ(simulator->render(stage_um, {}, frame, r.image.view()), sim::RenderStatus::ok);
  r.truth.assign(simulator->truth().begin(), simulator->truth().end());
  return r;
}

// Largest distance from each true centre to its detection; every truth must be found and every
// detection must be a truth (no false positives).
double worst_error(std::span<const Feature> found, std::span<const sim::FeatureTruth> truth) {
  EXPECT_EQ(found.size(), truth.size());
  double worst = 0.0;
  for (const auto& t : truth) {
    double best = 1e9;
    for (const auto& f : found) best = std::min(best, norm(f.centre_px - t.centre_px));
    EXPECT_LT(best, 1.0) << "missed the feature at " << t.centre_px.x << ", " << t.centre_px.y;
    worst = std::max(worst, best);
  }
  return worst;
}

// Each detection's distance to the nearest true centre, over `frames` renders of `scene` at the
// stages stage_of(k) (noise realisation k); `features` (optional) gets every detection and
// `counts` (optional) each frame's number of them.
template <class StageOf>
std::vector<double> detection_errors(const sim::SceneConfig& scene, int frames, StageOf stage_of,
                                     std::vector<Feature>* features = nullptr,
                                     std::vector<std::size_t>* counts = nullptr,
                                     const DetectorConfig& config = {}) {
  std::vector<double> errors;
  auto simulator = sim::CameraSimulator::create(scene);
  EXPECT_TRUE(simulator);
  if (!simulator) return errors;
  Image image(simulator->width(), simulator->height());
  DetectorWorkspace ws(config, image.width(), image.height());
  for (int k = 0; k < frames; ++k) {
    const Vec2 stage = stage_of(k);
    EXPECT_EQ(simulator->render(stage, {}, static_cast<std::uint64_t>(k), image.view()),
              sim::RenderStatus::ok);
    EXPECT_EQ(detect(image.view(), config, ws), DetectStatus::ok);
    if (counts != nullptr) counts->push_back(ws.features().size());
    for (const auto& f : ws.features()) {
      double best = 1e9;
      for (const auto& t : simulator->truth())
        best = std::min(best, norm(f.centre_px - t.centre_px));
      errors.push_back(best);
      if (features != nullptr) features->push_back(f);
    }
  }
  return errors;
}

// A scene whose µm are pixels (1 µm/px): features `size` px at `pitch` px, substrate and feature
// greys as given.
sim::SceneConfig scene_in_px(Vec2 size, Vec2 pitch, double background_grey, double feature_grey) {
  sim::SceneConfig scene;
  scene.camera.um_per_px_x = 1.0;
  scene.camera.um_per_px_y = 1.0;
  scene.pattern.feature_width_um = size.x;
  scene.pattern.feature_height_um = size.y;
  scene.pattern.pitch_x_um = pitch.x;
  scene.pattern.pitch_y_um = pitch.y;
  scene.pattern.background_grey = background_grey;
  scene.pattern.feature_grey = feature_grey;
  return scene;
}

double rms(const std::vector<double>& v) {
  double sum_sq = 0.0;
  for (double x : v) sum_sq += x * x;
  return v.empty() ? 0.0 : std::sqrt(sum_sq / static_cast<double>(v.size()));
}

// Over `frames` renders of `scene` at stage_of(k) (noise realisation k): each true centre's
// distance to its detection (those within 1 px), the true features 1 px or more inside the
// image that were not found (`missed`, with the frames), and detections of no true feature.
struct Found {
  std::vector<double> errors;
  std::vector<int> missed;  // the frame of each
  int false_positives = 0;
};
template <class StageOf>
Found found_inside(const sim::SceneConfig& scene, int frames, StageOf stage_of) {
  Found found;
  auto simulator = sim::CameraSimulator::create(scene);
  EXPECT_TRUE(simulator);
  if (!simulator) return found;
  Image image(simulator->width(), simulator->height());
  const DetectorConfig config;
  DetectorWorkspace ws(config, image.width(), image.height());
  const double half_w = 0.5 * scene.pattern.feature_width_um / scene.camera.um_per_px_x;
  const double half_h = 0.5 * scene.pattern.feature_height_um / scene.camera.um_per_px_y;
  for (int k = 0; k < frames; ++k) {
    EXPECT_EQ(simulator->render(stage_of(k), {}, static_cast<std::uint64_t>(k), image.view()),
              sim::RenderStatus::ok);
    EXPECT_EQ(detect(image.view(), config, ws), DetectStatus::ok);
    int matched = 0;
    for (const auto& t : simulator->truth()) {
      double best = 1e9;
      for (const auto& f : ws.features()) best = std::min(best, norm(f.centre_px - t.centre_px));
      const Vec2 c = t.centre_px;
      const bool inside = c.x - half_w >= 0.5 && c.x + half_w <= image.width() - 1.5 &&
                          c.y - half_h >= 0.5 && c.y + half_h <= image.height() - 1.5;
      if (best < 1.0) {
        found.errors.push_back(best);
        ++matched;
      } else if (inside) {
        found.missed.push_back(k);
      }
    }
    found.false_positives += static_cast<int>(ws.features().size()) - matched;
  }
  return found;
}

DetectorConfig with_method(Method m) {
  DetectorConfig c;
  c.method = m;
  return c;
}

TEST(FeatureDetector, EdgeFitFindsEveryCompleteFeatureOfTheDefaultSceneToAFewHundredths) {
  const Rendered r = render(sim::SceneConfig{});
  ASSERT_EQ(r.truth.size(), 16u);
  const DetectorConfig config;
  DetectorWorkspace ws(config, r.image.width(), r.image.height());
  ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
  EXPECT_LT(worst_error(ws.features(), r.truth), 0.04);
  for (const auto& f : ws.features()) {
    EXPECT_NEAR(f.width_px, 220.0 / 3.08, 0.1);
    EXPECT_NEAR(f.height_px, 80.0 / 3.08, 0.1);
    EXPECT_NEAR(f.orientation_deg, 0.0, 0.1);
    EXPECT_LT(f.quality_px, 0.1);
  }
}

TEST(FeatureDetector, EdgeFitStaysAccurateOverRandomSubpixelPositions) {
  Xoshiro256pp rng(4242);
  std::vector<Feature> features;
  const auto errors = detection_errors(
      sim::SceneConfig{}, 20,
      [&](int) {
        return Vec2{rng.uniform(0, 240), rng.uniform(0, 115)};
      },
      &features);
  ASSERT_GT(errors.size(), 150u);
  for (double d : errors) EXPECT_LT(d, 0.1);
  EXPECT_LT(rms(errors), 0.02);
  for (const Feature& f : features) EXPECT_FALSE(f.box.x == 0 || f.box.y == 0);
}

// With a blur whose tails reach beyond the windows, the levels must be taken at the same distance
// from the edge on both sides whatever its phase on the pixel grid: the two whole pixels beyond
// each window end gave 0.03 px RMS at σ 1.5 px (the same bias on a feature's top and bottom edges).
TEST(FeatureDetector, EdgeFitStaysAccurateUnderAHeavyBlur) {
  sim::SceneConfig scene;
  scene.optics.blur_sigma_px = 1.5;
  Xoshiro256pp rng(77);
  const auto errors = detection_errors(scene, 20, [&](int) {
    return Vec2{rng.uniform(0, 240), rng.uniform(0, 115)};
  });
  ASSERT_GT(errors.size(), 150u);
  for (double d : errors) EXPECT_LT(d, 0.1);
  EXPECT_LT(rms(errors), 0.02);
}

TEST(FeatureDetector, PaperMethodFindsEveryFeatureToItsPixelAccurateBox) {
  const Rendered r = render(sim::SceneConfig{}, {31.0, 7.0});
  const DetectorConfig config = with_method(Method::paper);
  DetectorWorkspace ws(config, r.image.width(), r.image.height());
  ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
  EXPECT_LT(worst_error(ws.features(), r.truth), 0.6);
  EXPECT_EQ(ws.edge_points().size(), 4 * r.truth.size());
}

TEST(FeatureDetector, AllocatesNothingAfterTheFirstFrame) {
  sim::SceneConfig shaded;  // a threshold that follows the shading (shading.hpp)
  shaded.optics.vignetting = 0.6;
  for (const auto& scene : {sim::SceneConfig{}, shaded}) {
    auto simulator = sim::CameraSimulator::create(scene);
    ASSERT_TRUE(simulator);
    Image image(simulator->width(), simulator->height());
    for (Method m : {Method::edge_fit, Method::paper}) {
      const DetectorConfig config = with_method(m);
      DetectorWorkspace ws(config, image.width(), image.height());
      (void)simulator->render({}, {}, 0, image.view());
      (void)detect(image.view(), config, ws);
      for (int frame = 1; frame < 5; ++frame) {
        (void)simulator->render({3.0 * frame, 1.0 * frame}, {}, static_cast<std::uint64_t>(frame),
                                image.view());
        testing::AllocationCounter counter;
        const DetectStatus status = detect(image.view(), config, ws);
        EXPECT_EQ(counter.count(), 0u);
        EXPECT_EQ(status, DetectStatus::ok);
        EXPECT_GE(ws.features().size(), 12u);
        EXPECT_EQ(ws.shaded(), m == Method::edge_fit && scene.optics.vignetting > 0);
      }
    }
  }
}

TEST(FeatureDetector, WorksInPlaceOnAStridedSubViewOfALargerBuffer) {
  const Rendered r = render(sim::SceneConfig{}, {12.0, 3.0});
  const int pad = 13;
  const int stride = r.image.width() + 2 * pad + 7;
  std::vector<std::uint8_t> buffer(
      static_cast<std::size_t>(stride) * static_cast<std::size_t>(r.image.height() + 2 * pad), 255);
  const GrayView big(buffer.data(), stride, r.image.height() + 2 * pad, stride);
  const GrayView sub = big.sub(pad, pad, r.image.width(), r.image.height());
  for (int y = 0; y < sub.height(); ++y)
    for (int x = 0; x < sub.width(); ++x) sub(x, y) = r.image.view()(x, y);
  const DetectorConfig config;
  DetectorWorkspace ws_plain(config, r.image.width(), r.image.height());
  DetectorWorkspace ws_sub(config, r.image.width(), r.image.height());
  ASSERT_EQ(detect(r.image.view(), config, ws_plain), DetectStatus::ok);
  ASSERT_EQ(detect(sub, config, ws_sub), DetectStatus::ok);
  ASSERT_EQ(ws_plain.features().size(), ws_sub.features().size());
  for (std::size_t i = 0; i < ws_plain.features().size(); ++i) {
    EXPECT_EQ(ws_plain.features()[i].centre_px, ws_sub.features()[i].centre_px);
  }
}

TEST(FeatureDetector, FindsDarkFeaturesOnABrightSubstrateByConfigOrAutomatically) {
  sim::SceneConfig scene;
  scene.pattern.background_grey = 200.0;
  scene.pattern.feature_grey = 40.0;
  const Rendered r = render(scene, {50.0, 20.0});
  DetectorConfig config;  // automatic
  DetectorWorkspace ws(config, r.image.width(), r.image.height());
  ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
  EXPECT_EQ(ws.polarity_used(), Polarity::dark);
  EXPECT_LT(worst_error(ws.features(), r.truth), 0.04);
  config.polarity = Polarity::dark;
  ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
  EXPECT_EQ(ws.features().size(), r.truth.size());
  config.polarity = Polarity::bright;  // the substrate is one blob touching the border
  ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
  EXPECT_TRUE(ws.features().empty());
}

TEST(FeatureDetector, ReportsNoFeatureThatTheImageBorderCuts) {
  // Half a pitch off: the outer columns and rows of features are cut by the border.
  const Rendered r = render(sim::SceneConfig{}, {120.0, 57.5});
  const DetectorConfig config;
  DetectorWorkspace ws(config, r.image.width(), r.image.height());
  ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
  EXPECT_GT(ws.rejected_incomplete(), 0);
  EXPECT_LT(worst_error(ws.features(), r.truth), 0.04);
}

TEST(FeatureDetector, FindsSquaresInAVgaFrame) {
  sim::SceneConfig scene;
  scene.camera.width_px = 640;
  scene.camera.height_px = 480;
  scene.pattern.feature_width_um = 90.0;
  scene.pattern.feature_height_um = 90.0;
  scene.pattern.pitch_x_um = 120.0;
  scene.pattern.pitch_y_um = 120.0;
  const Rendered r = render(scene, {10.0, 20.0});
  ASSERT_GT(r.truth.size(), 150u);
  const DetectorConfig config;
  DetectorWorkspace ws(config, 640, 480);
  ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
  EXPECT_LT(worst_error(ws.features(), r.truth), 0.05);
}

TEST(FeatureDetector, HandlesRotationUpToFiveDegrees) {
  for (double rotation : {-5.0, 5.0}) {
    sim::SceneConfig scene;
    scene.camera.rotation_deg = rotation;
    const Rendered r = render(scene, {40.0, 30.0});
    const DetectorConfig config;
    DetectorWorkspace ws(config, r.image.width(), r.image.height());
    ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
    EXPECT_LT(worst_error(ws.features(), r.truth), 0.05) << "rotation " << rotation;
    for (const auto& f : ws.features()) EXPECT_NEAR(f.orientation_deg, rotation, 0.2);
  }
}

// The box's central half of a short edge reaches past its ends beyond ±7° (the default 71 × 26 px
// rectangles: its rows then crossed the long edges, and every centre was off by up to 0.5 px with
// the fit's residual reported as good, or by tens of px), the search for a top edge's coarse
// crossing began on the next row's feature beyond ±10°, and the fill gate of 0.6 refused
// rectangles beyond ±12°. Rectangles now hold to ±25°, squares to ±35°.
TEST(FeatureDetector, HandlesRotationFarBeyondFiveDegrees) {
  struct Case {
    double rotation_deg;
    double size_um;  // 0: the default rectangles
  };
  for (const Case c : {Case{10.0, 0.0}, Case{-10.0, 0.0}, Case{18.0, 0.0}, Case{-25.0, 0.0},
                       Case{35.0, 90.0}, Case{-22.0, 90.0}}) {
    sim::SceneConfig scene;
    scene.camera.width_px = 640;
    scene.camera.height_px = 480;
    scene.camera.rotation_deg = c.rotation_deg;
    if (c.size_um > 0.0) {
      scene.pattern.feature_width_um = scene.pattern.feature_height_um = c.size_um;
      scene.pattern.pitch_x_um = scene.pattern.pitch_y_um = c.size_um + 30.0;
    }
    const Rendered r = render(scene, {10.0, 20.0});
    ASSERT_GT(r.truth.size(), 80u);
    const DetectorConfig config;
    DetectorWorkspace ws(config, 640, 480);
    ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
    EXPECT_LT(worst_error(ws.features(), r.truth), 0.05) << "rotation " << c.rotation_deg;
    for (const auto& f : ws.features()) {
      EXPECT_NEAR(f.orientation_deg, c.rotation_deg, 0.2) << "rotation " << c.rotation_deg;
    }
  }
}

// Squares turned by 45° have no edge nearer one of the two directions the edge windows run in:
// the fits' points scatter about their lines by 2 to 3.5 px (centres were off by up to 1 px
// with them). Such a fit is not reported: a detection is the truth or nothing.
TEST(FeatureDetector, AFitWhoseEdgesAreNotStraightIsNotReported) {
  sim::SceneConfig scene;
  scene.camera.width_px = 640;
  scene.camera.height_px = 480;
  scene.camera.rotation_deg = 45.0;
  scene.pattern.feature_width_um = scene.pattern.feature_height_um = 90.0;
  scene.pattern.pitch_x_um = scene.pattern.pitch_y_um = 120.0;
  const Rendered r = render(scene, {10.0, 20.0});
  const DetectorConfig config;
  DetectorWorkspace ws(config, 640, 480);
  ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
  EXPECT_GT(ws.failed_fits(), 100);
  for (const auto& f : ws.features()) {
    double best = 1e9;
    for (const auto& t : r.truth) best = std::min(best, norm(f.centre_px - t.centre_px));
    EXPECT_LT(best, 0.05);
    EXPECT_LE(f.quality_px, config.max_quality_px);
  }
}

// A rotated feature whose bottom edge runs to 1 px from the image border has substrate pixels
// beyond its windows only at one end of that edge: a level slope fitted to those few and
// extrapolated along the rest moved the edge by up to 0.14 px with the default read noise.
TEST(FeatureDetector, AnEdgeAtTheImageBorderKeepsItsAccuracy) {
  for (double rotation : {-2.0, 2.0}) {
    for (const Vec2 stage : {Vec2{115.5, 5.5}, Vec2{115.5, -3.0}}) {
      sim::SceneConfig scene;
      scene.camera.rotation_deg = rotation;
      std::vector<Feature> features;
      const auto errors = detection_errors(
          scene, 40, [&](int) { return stage; }, &features);
      const int height = scene.camera.height_px;
      EXPECT_TRUE(std::any_of(features.begin(), features.end(), [&](const Feature& f) {
        return f.box.y <= 2 || f.box.y + f.box.height >= height - 2;
      })) << "the scene must have a feature at the border";
      EXPECT_LT(*std::max_element(errors.begin(), errors.end()), 0.04)
          << "rotation " << rotation << ", stage " << stage.x << ", " << stage.y;
    }
  }
}

// Features 3.9 px apart (228 µm wide at a 240 µm pitch): the neighbour's blur reaches the 2 px
// substrate level region beyond each left and right edge, which then borrow the substrate level
// of the top and bottom edges. Before, a top edge at the image border borrowed the contaminated
// one: RMS 0.035 px, centres up to 0.16 px off, widths 0.42 px short.
TEST(FeatureDetector, FeaturesCloseTogetherKeepTheirAccuracy) {
  sim::SceneConfig scene;
  scene.pattern.feature_width_um = 228.0;
  Xoshiro256pp rng(11);
  std::vector<Feature> features;
  std::vector<std::size_t> counts;
  const auto errors = detection_errors(
      scene, 40,
      [&](int) {
        return Vec2{rng.uniform(0.0, scene.pattern.pitch_x_um),
                    rng.uniform(0.0, scene.pattern.pitch_y_um)};
      },
      &features, &counts);
  ASSERT_EQ(counts.size(), 40u);
  for (std::size_t n : counts) EXPECT_GE(n, 7u);  // at least one complete row of 7 a frame
  EXPECT_LT(rms(errors), 0.01);
  EXPECT_LT(*std::max_element(errors.begin(), errors.end()), 0.05);
  const double width_px = scene.pattern.feature_width_um / scene.camera.um_per_px_x;
  double width_error = 0.0;
  for (const Feature& f : features) width_error += f.width_px - width_px;
  EXPECT_LT(std::abs(width_error / static_cast<double>(features.size())), 0.05);
}

// Features crowded on every side, 4.0 px apart in x and 5.3 px in y: no edge has the substrate
// clear beyond it to lend its level to the others, and the gaps in x are narrower than the window
// and level region need (edge_pass.hpp: gap_positions()). Before, this test measured RMS 0.041 px
// and 0.17 px at most, the two rows of a frame off in opposite directions.
TEST(FeatureDetector, FeaturesCrowdedOnEverySideKeepTheirAccuracy) {
  sim::SceneConfig scene;
  scene.pattern.feature_width_um = 227.7;
  scene.pattern.feature_height_um = 98.6;
  Xoshiro256pp rng(12);
  const Found found = found_inside(scene, 40, [&](int) {
    return Vec2{rng.uniform(0.0, scene.pattern.pitch_x_um),
                rng.uniform(0.0, scene.pattern.pitch_y_um)};
  });
  EXPECT_TRUE(found.missed.empty());
  EXPECT_EQ(found.false_positives, 0);
  ASSERT_GT(found.errors.size(), 280u);
  const double worst = *std::max_element(found.errors.begin(), found.errors.end());
  std::printf("crowded on every side: RMS %.4f px, max %.4f px over %zu centres\n",
              rms(found.errors), worst, found.errors.size());
  EXPECT_LT(rms(found.errors), 0.015);
  EXPECT_LT(worst, 0.05);
}

// Features of 8 x 8 px: the corner margin (3 px a side) would leave 2 px of each edge, too few
// points for a line; it is capped at a quarter of the edge.
TEST(FeatureDetector, FindsSmallFeatures) {
  sim::SceneConfig scene;
  scene.camera.width_px = 200;
  scene.camera.height_px = 100;
  scene.pattern.feature_width_um = scene.pattern.feature_height_um = 8 * 3.08;
  scene.pattern.pitch_x_um = scene.pattern.pitch_y_um = 14 * 3.08;
  const Rendered r = render(scene, {5.0, 3.0});
  const DetectorConfig config;
  DetectorWorkspace ws(config, r.image.width(), r.image.height());
  ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
  EXPECT_EQ(ws.failed_fits(), 0);
  double sum_sq = 0.0;
  int n = 0;
  for (const auto& t : r.truth) {
    // 4 px from the centre to an edge, and 2 px of blur beyond it inside the image.
    const Vec2 c = t.centre_px;
    if (c.x < 5.5 || c.y < 5.5 || c.x > r.image.width() - 6.5 || c.y > r.image.height() - 6.5) {
      continue;
    }
    double best = 1e9;
    for (const auto& f : ws.features()) best = std::min(best, norm(f.centre_px - c));
    EXPECT_LT(best, 0.08) << "the feature at " << c.x << ", " << c.y;
    sum_sq += best * best;
    ++n;
  }
  ASSERT_GT(n, 60);
  EXPECT_LT(std::sqrt(sum_sq / n), 0.03);
}

TEST(FeatureDetector, RejectsDustAndMergedFeatures) {
  Rendered r = render(sim::SceneConfig{});
  const GrayView v = r.image.view();
  // Dust: a 3 × 3 bright speck on the substrate between two rows.
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 3; ++x) v(300 + x, 34 + y) = 220;
  // A bridge merges the first two features of the top row.
  const Vec2 a = r.truth[0].centre_px, b = r.truth[1].centre_px;
  for (int x = static_cast<int>(a.x); x <= static_cast<int>(b.x); ++x)
    for (int y = -2; y <= 2; ++y) v(x, static_cast<int>(a.y) + y) = 200;
  const DetectorConfig config;
  DetectorWorkspace ws(config, v.width(), v.height());
  ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
  EXPECT_EQ(ws.features().size(), r.truth.size() - 2);
  for (const auto& f : ws.features()) {
    EXPECT_GT(norm(f.centre_px - a), 5.0);
    EXPECT_GT(norm(f.centre_px - b), 5.0);
  }
  EXPECT_GE(ws.rejected_size(), 1);
}

// A defect on an edge moves a few edge points by about a pixel; the robust line fit drops them, on
// a top edge (columns) and on a left edge (rows) alike: the feature's centre hardly moves, where
// keeping the points would move it by several hundredths of a pixel.
TEST(FeatureDetector, EdgeDefectsAreOutliersOfTheEdgeLine) {
  const Rendered clean = render(sim::SceneConfig{});
  const DetectorConfig config;
  DetectorWorkspace ws(config, clean.image.width(), clean.image.height());
  ASSERT_EQ(detect(clean.image.view(), config, ws), DetectStatus::ok);
  const auto nearest = [](std::span<const Feature> found, Vec2 p) {
    const Feature* best = nullptr;
    for (const Feature& f : found) {
      if (best == nullptr || norm(f.centre_px - p) < norm(best->centre_px - p)) best = &f;
    }
    return best;
  };
  const Vec2 t = clean.truth[3].centre_px;
  const Feature* before = nearest(ws.features(), t);
  ASSERT_NE(before, nullptr);
  const Vec2 centre_before = before->centre_px;
  const double half_w = 0.5 * before->width_px, half_h = 0.5 * before->height_px;
  Rendered r = render(sim::SceneConfig{});
  const GrayView v = r.image.view();
  const auto substrate = v(static_cast<int>(t.x), 2);
  // Three columns of the top edge and two rows of the left edge dimmed to the substrate just
  // inside the feature: those profiles see the edge about a pixel inside.
  const int top = static_cast<int>(std::lround(t.y - half_h));
  const int left = static_cast<int>(std::lround(t.x - half_w));
  for (int k = 0; k < 3; ++k) {
    v(static_cast<int>(t.x) - 10 + k, top) = substrate;
    v(static_cast<int>(t.x) - 10 + k, top + 1) = substrate;
  }
  for (int k = 0; k < 2; ++k) {
    v(left, static_cast<int>(t.y) - 2 + k) = substrate;
    v(left + 1, static_cast<int>(t.y) - 2 + k) = substrate;
  }
  ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
  const Feature* after = nearest(ws.features(), t);
  ASSERT_NE(after, nullptr);
  EXPECT_LT(std::abs(after->centre_px.x - centre_before.x), 0.005);
  EXPECT_LT(std::abs(after->centre_px.y - centre_before.y), 0.005);
  EXPECT_LT(after->quality_px, 0.1);
}

TEST(FeatureDetector, RefusesEmptyAndOnePixelImages) {
  const DetectorConfig config;
  DetectorWorkspace ws(config, 16, 16);
  std::uint8_t pixel = 100;
  EXPECT_EQ(detect(ConstGrayView{}, config, ws), DetectStatus::image_too_small);
  EXPECT_EQ(detect(ConstGrayView(&pixel, 1, 1), config, ws), DetectStatus::image_too_small);
  const Image big(17, 16);
  EXPECT_EQ(detect(big.view(), config, ws), DetectStatus::image_too_large);
}

TEST(FeatureDetector, GivesAnEmptyListForUniformNoiseOnlyAndSaturatedImages) {
  const DetectorConfig config;
  DetectorWorkspace ws(config, 64, 48);
  for (int level : {0, 128, 255}) {
    const Image uniform(64, 48, static_cast<std::uint8_t>(level));
    EXPECT_EQ(detect(uniform.view(), config, ws), DetectStatus::ok);
    EXPECT_TRUE(ws.features().empty()) << "level " << level;
  }
  Image noise(64, 48);
  Xoshiro256pp rng(7);
  NormalSampler normal;
  for (auto& p : noise.pixels())
    p = static_cast<std::uint8_t>(std::clamp(100.0 + 3.0 * normal(rng), 0.0, 255.0));
  EXPECT_EQ(detect(noise.view(), config, ws), DetectStatus::ok);
  EXPECT_TRUE(ws.features().empty());
  // A smooth ramp and a vignetted blank frame, noisy: Otsu splits them, nothing is a feature.
  Image ramp(64, 48), shaded(64, 48);
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; ++x) {
      const double r2 =
          ((x - 31.5) * (x - 31.5) + (y - 23.5) * (y - 23.5)) / (31.5 * 31.5 + 23.5 * 23.5);
      ramp.view()(x, y) =
          static_cast<std::uint8_t>(std::clamp(40.0 + 2.5 * x + 2.0 * normal(rng), 0.0, 255.0));
      shaded.view()(x, y) = static_cast<std::uint8_t>(
          std::clamp(200.0 * (1.0 - 0.3 * r2) + 2.0 * normal(rng), 0.0, 255.0));
    }
  }
  EXPECT_EQ(detect(ramp.view(), config, ws), DetectStatus::ok);
  EXPECT_TRUE(ws.features().empty());
  EXPECT_EQ(detect(shaded.view(), config, ws), DetectStatus::ok);
  EXPECT_TRUE(ws.features().empty());
}

// A dim frame, the features 20 grey above the substrate at noise σ 2 (the default scene's 160 and
// 2): every feature 1 px or more inside the image is found, to about the default's error scaled
// by the contrast (a gate on the class means 20 grey apart found none). Frame 15 has its lower
// row 1.1 px above the image's last row, where noise puts a pixel of that row over the
// threshold, joined to a feature (labelling.hpp: 3 of 7 were lost).
TEST(FeatureDetector, FindsEveryFeatureOfADimFrame) {
  for (double contrast : {20.0, -20.0}) {
    sim::SceneConfig scene;
    scene.pattern.feature_grey = scene.pattern.background_grey + contrast;
    const Found found = found_inside(scene, 16, [](int k) {
      return k == 15 ? Vec2{235.78, 100.33} : Vec2{37.0 * k, 19.0 * k};
    });
    EXPECT_TRUE(found.missed.empty()) << "contrast " << contrast << ": the first in frame "
                                      << (found.missed.empty() ? -1 : found.missed[0]);
    EXPECT_EQ(found.false_positives, 0) << "contrast " << contrast;
    ASSERT_FALSE(found.errors.empty());
    EXPECT_LT(rms(found.errors), 0.1) << "contrast " << contrast;
    EXPECT_LT(*std::max_element(found.errors.begin(), found.errors.end()), 0.3)
        << "contrast " << contrast;
  }
}

// Shading one global threshold cannot follow: a dim frame shaded 30 % towards its corners, whose
// global classes overlap (all its features were lost), and 60 % vignetting, whose dimmed features
// shrank in the thresholded image (centres 1.3 px off, reported as good; some lost).
TEST(FeatureDetector, FollowsTheShadingWhereOneGlobalThresholdCannot) {
  sim::SceneConfig dim;
  dim.pattern.feature_grey = dim.pattern.background_grey + 30.0;
  dim.optics.vignetting = 0.3;
  sim::SceneConfig strong;
  strong.optics.vignetting = 0.6;
  for (const auto& [name, scene] : {std::pair{"dim", dim}, std::pair{"strong", strong}}) {
    const Found found = found_inside(scene, 16, [](int k) {
      return k == 15 ? Vec2{143.0, 175.0} : Vec2{37.0 * k, 19.0 * k};
    });
    EXPECT_TRUE(found.missed.empty())
        << name << ": the first in frame " << (found.missed.empty() ? -1 : found.missed[0]);
    EXPECT_EQ(found.false_positives, 0) << name;
    ASSERT_FALSE(found.errors.empty());
    EXPECT_LT(rms(found.errors), 0.1) << name;
    EXPECT_LT(*std::max_element(found.errors.begin(), found.errors.end()), 0.25) << name;
  }
}

TEST(FeatureDetector, AFrameLitEvenlyEnoughKeepsTheGlobalThreshold) {
  sim::SceneConfig shaded;
  shaded.optics.vignetting = 0.6;
  sim::SceneConfig full_frame;
  full_frame.camera.width_px = 640;
  full_frame.camera.height_px = 480;
  sim::SceneConfig vignetted;  // detect_accuracy's "vignetting 30 %"
  vignetted.optics.vignetting = 0.3;
  for (const auto& [scene, expected] :
       {std::pair{sim::SceneConfig{}, false}, std::pair{full_frame, false},
        std::pair{vignetted, false}, std::pair{shaded, true}}) {
    const Rendered r = render(scene, {41.0, 13.0});
    const DetectorConfig config;
    DetectorWorkspace ws(config, r.image.width(), r.image.height());
    ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
    EXPECT_EQ(ws.shaded(), expected) << "vignetting " << scene.optics.vignetting;
    // The paper's method thresholds globally, as written.
    DetectorWorkspace paper(with_method(Method::paper), r.image.width(), r.image.height());
    ASSERT_EQ(detect(r.image.view(), with_method(Method::paper), paper), DetectStatus::ok);
    EXPECT_FALSE(paper.shaded());
  }
}

// Shading across an edge: 40 % vignetting falls by 0.1 to 0.3 % a pixel near the border of a
// 640 × 480 frame. The area positions took each side's level as constant across its window, and
// pulled the features more than 200 px from the frame's centre towards it, by 0.008 px on
// average, noise-free (now 0.002 px): the levels' slope across the edges now comes from the two
// sides of the feature.
TEST(FeatureDetector, VignettingDoesNotPullTheCentresTowardsTheFramesCentre) {
  sim::SceneConfig scene;
  scene.camera.width_px = 640;
  scene.camera.height_px = 480;
  scene.optics.vignetting = 0.4;
  scene.sensor.read_noise_grey = 0.0;
  const Rendered r = render(scene, {13.0, 7.0});
  const DetectorConfig config;
  DetectorWorkspace ws(config, r.image.width(), r.image.height());
  ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
  ASSERT_EQ(ws.features().size(), r.truth.size());
  const Vec2 middle{0.5 * (scene.camera.width_px - 1), 0.5 * (scene.camera.height_px - 1)};
  double outward = 0.0;  // Σ of the errors' components away from the frame's centre, far out
  int far = 0;
  for (const auto& t : r.truth) {
    const Vec2 from_middle = t.centre_px - middle;
    if (norm(from_middle) < 200.0) continue;
    const Feature* f = &ws.features()[0];
    for (const auto& g : ws.features())
      if (norm(g.centre_px - t.centre_px) < norm(f->centre_px - t.centre_px)) f = &g;
    outward += dot(f->centre_px - t.centre_px, from_middle) / norm(from_middle);
    ++far;
  }
  ASSERT_GE(far, 20);
  EXPECT_LT(std::abs(outward / far), 0.003) << far << " features";
}

// 60 % vignetting on the strip, noise-free: an edge with no substrate level of its own (a
// neighbour close, or the image border) borrows one from the perpendicular edges, taken some
// 6 px inside the feature and once held constant along the edge; both now follow the shading
// (the largest error over these 40 frames 0.069 → 0.028 px, the RMS 0.0085 → 0.0058 px).
TEST(FeatureDetector, BorrowedSubstrateLevelsFollowTheShading) {
  sim::SceneConfig scene;
  scene.optics.vignetting = 0.6;
  scene.sensor.read_noise_grey = 0.0;
  const std::vector<double> errors = detection_errors(scene, 40, [](int k) {
    return Vec2{7.3 * k, 3.1 * k};
  });
  ASSERT_GT(errors.size(), 350u);
  EXPECT_LT(*std::max_element(errors.begin(), errors.end()), 0.035);
  EXPECT_LT(rms(errors), 0.0075);
}

// A soft focus (blur σ 2.3 px), 30 % vignetting, turned by 2.5°, noise-free, gaps of 26 px:
// with the window of ±2 px the blur's tails reach the level regions, the neighbour test takes
// them for neighbours on every edge, and the passes close only part of the gap from the coarse
// lines. The window now widens with the measured blur (edge_window.hpp): 5 px here. Fixed at
// 2 px (the window before), these frames' centres err by 0.067 px RMS and 0.13 px at most;
// widened, 0.010 and 0.035 px.
TEST(FeatureDetector, TheEdgeWindowWidensWithTheBlur) {
  sim::SceneConfig scene;
  scene.camera.width_px = 640;
  scene.camera.height_px = 480;
  scene.camera.rotation_deg = 2.5;
  scene.optics.blur_sigma_px = 2.3;
  scene.optics.vignetting = 0.3;
  scene.sensor.read_noise_grey = 0.0;
  scene.pattern.pitch_x_um = 300.0;
  scene.pattern.pitch_y_um = 160.0;
  const auto errors_with = [&scene](double max_window_px, std::vector<Feature>& features) {
    DetectorConfig config;
    config.max_edge_window_px = max_window_px;
    return detection_errors(
        scene, 3,
        [](int k) {
          return Vec2{23.0 * k, 11.0 * k};
        },
        &features, nullptr, config);
  };
  std::vector<Feature> features;
  const std::vector<double> fixed = errors_with(2.0, features);
  features.clear();
  const std::vector<double> widened = errors_with(8.0, features);
  const double blur = features.empty() ? 0.0 : features.back().blur_px;
  ASSERT_GT(widened.size(), 120u);
  EXPECT_EQ(widened.size(), fixed.size());
  EXPECT_NEAR(blur, 2.3, 0.1);
  EXPECT_EQ(EdgeWindows(2.0, 8.0).for_blur(blur).window_px(), 5.0);
  EXPECT_LT(rms(widened), 0.02);
  EXPECT_LT(*std::max_element(widened.begin(), widened.end()), 0.06);
}

// A heavy blur (σ 2.4 px: windows of ±5 px) and 40 % vignetting, features whose left or right
// edge lies a few px from the image border, and rows 10 px apart: the top and bottom edges are
// crowded, and the substrate region beyond the edge at the border lies partly or wholly outside
// the image. That edge took its substrate level from the opposite edge, 62 px away, where the
// vignetting had left it some 10 grey brighter: 8 of these 40 centres were off by 0.45 to
// 0.73 px. Now an edge that cannot see beyond its region but has its own levels keeps them where
// the opposite edge is clear (a regular pattern's gaps are alike on both sides), and one without
// is given the opposite edge's level carried by the shading: 0.086 px at most.
TEST(FeatureDetector, AFeatureAtTheBorderOfAShadedBlurredFrameTakesItsSubstrateShaded) {
  sim::SceneConfig scene = scene_in_px({62.0, 24.0}, {121.4, 34.5}, 60.0, 120.0);
  scene.optics.blur_sigma_px = 2.4;
  scene.optics.vignetting = 0.4;
  scene.sensor.read_noise_grey = 0.2;
  const double stages_x[] = {27.0, 33.0, 87.0, 90.0};
  std::vector<Feature> features;
  const std::vector<double> errors = detection_errors(
      scene, 4,
      [&](int k) {
        return Vec2{stages_x[k], 5.0};
      },
      &features);
  ASSERT_EQ(errors.size(), features.size());
  int at_border = 0;
  for (std::size_t i = 0; i < errors.size(); ++i) {
    const Box& box = features[i].box;
    at_border += box.x < 10 || box.x + box.width > scene.camera.width_px - 10 ? 1 : 0;
    EXPECT_LT(errors[i], 0.1) << "the feature at " << features[i].centre_px.x << ", "
                              << features[i].centre_px.y;
  }
  EXPECT_GE(at_border, 6);
}

// Read noise of 5 grey against 80 of contrast, shaded down to some 50 at the corners: the noise
// adds its variance to every squared difference of the blur's ratio (pixel_locking.hpp), and the
// first estimate, taken without that share off, put σ 2.4 px at 0.6 to 0.9 px on many features,
// below the 0.9 px from which it is measured again: their window kept ±2 px. Here the mean blur
// was 1.85 px, the centres off by 0.168 px RMS and 0.417 px at most. The first estimate now
// takes the noise's share off too: 2.48 px, 0.049 px RMS, 0.099 px at most.
TEST(FeatureDetector, TheBlurIsMeasuredLessTheReadNoise) {
  sim::SceneConfig scene = scene_in_px({81.0, 75.0}, {147.9, 91.7}, 100.0, 180.0);
  scene.camera.width_px = 640;
  scene.camera.height_px = 480;
  scene.camera.rotation_deg = 3.6;
  scene.optics.blur_sigma_px = 2.4;
  scene.optics.vignetting = 0.4;
  scene.sensor.read_noise_grey = 5.1;
  std::vector<Feature> features;
  const std::vector<double> errors = detection_errors(
      scene, 2,
      [](int k) {
        return Vec2{41.0 * k, 17.0 * k};
      },
      &features);
  ASSERT_GT(errors.size(), 25u);
  double blur_sum = 0.0;
  for (const Feature& f : features) blur_sum += f.blur_px;
  const double mean_blur = blur_sum / static_cast<double>(features.size());
  EXPECT_NEAR(mean_blur, 2.4, 0.3);
  EXPECT_LT(rms(errors), 0.06);
  EXPECT_LT(*std::max_element(errors.begin(), errors.end()), 0.2);
}

// A dim frame shaded 30 % towards its corners: a feature that the border cuts is shaded below the
// threshold before the border, so its blob keeps off the border (frame 3: by 2 px) or touches
// it with one pixel (frame 0), and its edge there is the threshold's. Each was reported, off by
// what the border cut (frame 3: 0.4 px); its fitted size and corners tell it now.
TEST(FeatureDetector, ReportsNoFeatureThatTheBorderCutsInAShadedDimFrame) {
  sim::SceneConfig scene;
  scene.pattern.feature_grey = scene.pattern.background_grey + 30.0;
  scene.optics.vignetting = 0.3;
  auto simulator = sim::CameraSimulator::create(scene);
  ASSERT_TRUE(simulator);
  Image image(simulator->width(), simulator->height());
  const DetectorConfig config;
  DetectorWorkspace ws(config, image.width(), image.height());
  const std::pair<std::uint64_t, Vec2> frames[] = {{0, {253.32655545751444, 227.38632088209073}},
                                                   {3, {235.13957671043178, 90.99381782367824}}};
  for (const auto& [frame, stage] : frames) {
    ASSERT_EQ(simulator->render(stage, {}, frame, image.view()), sim::RenderStatus::ok);
    ASSERT_EQ(detect(image.view(), config, ws), DetectStatus::ok);
    EXPECT_GE(ws.features().size(), 7u) << "frame " << frame;
    for (const auto& f : ws.features()) {
      double best = 1e9;
      for (const auto& t : simulator->truth())
        best = std::min(best, norm(f.centre_px - t.centre_px));
      EXPECT_LT(best, 0.2) << "frame " << frame << ": the feature at " << f.centre_px.x << ", "
                           << f.centre_px.y;
    }
  }
}

// A blob with one pixel on the border: complete for edge-fit, whose fitted edges and size tell a
// cut feature (drop_cut()), incomplete for the paper method, which has only the box. Two make it
// incomplete for both: the frame has no candidate then, and the blob accepted in the frame before
// was fitted again (the gates kept its mark).
TEST(FeatureDetector, ThePaperMethodTakesOnePixelOnTheBorderAsIncomplete) {
  Image image(40, 30, 40);
  for (int y = 5; y < 15; ++y)
    for (int x = 2; x < 22; ++x) image.view()(x, y) = 200;
  image.view()(1, 9) = 200;
  image.view()(0, 9) = 200;  // one pixel on the border, joined to the rectangle
  DetectorConfig config;
  config.polarity = Polarity::bright;
  config.method = Method::paper;
  DetectorWorkspace ws(config, image.width(), image.height());
  ASSERT_EQ(detect(image.view(), config, ws), DetectStatus::ok);
  EXPECT_TRUE(ws.features().empty());
  EXPECT_EQ(ws.rejected_incomplete(), 1);
  config.method = Method::edge_fit;
  ASSERT_EQ(detect(image.view(), config, ws), DetectStatus::ok);
  EXPECT_EQ(ws.features().size(), 1u);
  image.view()(0, 10) = 200;  // two: incomplete for either
  config.method = Method::edge_fit;
  ASSERT_EQ(detect(image.view(), config, ws), DetectStatus::ok);
  EXPECT_TRUE(ws.features().empty());
  EXPECT_EQ(ws.rejected_incomplete(), 1);
}

TEST(FeatureDetector, StillFindsFeaturesWhoseGreyIsClippedAt255) {
  sim::SceneConfig scene;
  scene.pattern.feature_grey = 300.0;  // over-exposed: the sensor clips at 255
  const Rendered r = render(scene);
  const DetectorConfig config;
  DetectorWorkspace ws(config, r.image.width(), r.image.height());
  ASSERT_EQ(detect(r.image.view(), config, ws), DetectStatus::ok);
  EXPECT_GT(ws.saturated_px(), 1000);
  EXPECT_LT(worst_error(ws.features(), r.truth), 0.1);
}

TEST(FeatureDetector, DetectPartThresholdsAPartAsTheWholeFrame) {
  const Rendered r = render(sim::SceneConfig{});
  const DetectorConfig config;
  DetectorWorkspace whole(config, r.image.width(), r.image.height());
  ASSERT_EQ(detect(r.image.view(), config, whole), DetectStatus::ok);
  ASSERT_EQ(whole.features().size(), 16u);
  // A view around each feature, cut into its neighbours and clipped at the image border.
  DetectorWorkspace part(config, 100, 60);
  for (const Feature& f : whole.features()) {
    const int x0 = std::max(f.box.x - 9, 0);
    const int y0 = std::max(f.box.y - 9, 0);
    const int x1 = std::min(f.box.x + f.box.width + 9, r.image.width());
    const int y1 = std::min(f.box.y + f.box.height + 9, r.image.height());
    const ConstGrayView view = ConstGrayView(r.image.view()).sub(x0, y0, x1 - x0, y1 - y0);
    ASSERT_EQ(detect_part(view, x0, y0, config, whole, part), DetectStatus::ok);
    EXPECT_EQ(part.threshold(), whole.threshold());
    ASSERT_EQ(part.features().size(), 1u)
        << "the feature at " << f.centre_px.x << ", " << f.centre_px.y;
    const Feature& g = part.features()[0];
    EXPECT_EQ(g.box.x + x0, f.box.x);
    EXPECT_EQ(g.box.y + y0, f.box.y);
    EXPECT_EQ(g.box.width, f.box.width);
    EXPECT_EQ(g.box.height, f.box.height);
    EXPECT_LT(norm(g.centre_px + Vec2{double(x0), double(y0)} - f.centre_px), 0.01);
  }
}

TEST(FeatureDetector, ValidationNamesEveryBadField) {
  DetectorConfig c;
  c.edge_window_px = 0.0;
  c.histogram_row_step = 0;
  const Error e = validate(c);
  ASSERT_EQ(e.messages().size(), 2u);
  EXPECT_EQ(e.messages()[0], "detect: histogram_row_step = 0: must be in [1, 16]");
  EXPECT_EQ(e.messages()[1], "detect: edge_window_px = 0: must be in [1, 8]");
  EXPECT_TRUE(validate(DetectorConfig{}).empty());
}

}  // namespace
}  // namespace kiloservo::detect
