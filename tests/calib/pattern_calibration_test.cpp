// SPDX-License-Identifier: MIT
#include "kiloservo/calib/pattern_calibration.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "kiloservo/calib/lattice_indexing.hpp"
#include "kiloservo/core/random.hpp"
#include "kiloservo/detect/feature_detector.hpp"
#include "kiloservo/sim/camera_simulator.hpp"

namespace kiloservo::calib {
namespace {

sim::SceneConfig full_frame_scene() {
  sim::SceneConfig scene;
  scene.camera.width_px = 640;
  scene.camera.height_px = 480;
  scene.camera.um_per_px_x = 3.08;
  scene.camera.um_per_px_y = 3.11;
  scene.camera.rotation_deg = 0.7;
  scene.camera.skew_deg = 0.2;
  scene.camera.k1 = 0.00125;  // the image corners move by k1·R = 0.5 px
  scene.camera.principal_point_x = 331.0;
  scene.camera.principal_point_y = 228.0;
  return scene;
}

// Detected centres of frames rendered at `stages`.
std::vector<CalibrationView> views_of(const sim::SceneConfig& scene,
                                      const std::vector<Vec2>& stages) {
  auto simulator = sim::CameraSimulator::create(scene);
  EXPECT_TRUE(simulator) << (simulator ? "" : simulator.error().what());
  Image image(simulator->width(), simulator->height());
  const detect::DetectorConfig config;
  detect::DetectorWorkspace ws(config, image.width(), image.height());
  std::vector<CalibrationView> views;
  for (std::size_t k = 0; k < stages.size(); ++k) {
    EXPECT_EQ(simulator->render(stages[k], {}, k, image.view()), sim::RenderStatus::ok);
    EXPECT_EQ(detect::detect(image.view(), config, ws), detect::DetectStatus::ok);
    CalibrationView view{"frame" + std::to_string(k), {}, {}};
    for (const auto& f : ws.features()) {
      view.centres_px.push_back(f.centre_px);
      view.sizes_px.push_back({f.width_px, f.height_px});
    }
    views.push_back(std::move(view));
  }
  return views;
}

std::vector<Vec2> stage_positions(int n, std::uint64_t seed) {
  Xoshiro256pp rng(seed);
  std::vector<Vec2> out;
  for (int k = 0; k < n; ++k) out.push_back({rng.uniform(-500, 500), rng.uniform(-300, 300)});
  return out;
}

TEST(PatternCalibration, FullFramesRecoverScaleRotationSkewAndDistortion) {
  const std::uint64_t seed = 5;
  SCOPED_TRACE("seed " + std::to_string(seed));
  const sim::SceneConfig scene = full_frame_scene();
  const auto views = views_of(scene, stage_positions(6, seed));
  CalibrationOptions options;
  auto result = calibrate(views, 640, 480, options);
  ASSERT_TRUE(result) << result.error().what();
  const CameraParams& p = result->params;
  EXPECT_LT(std::abs(p.um_per_px_x / 3.08 - 1.0), 50e-6);
  EXPECT_LT(std::abs(p.um_per_px_y / 3.11 - 1.0), 50e-6);
  EXPECT_LT(std::abs(p.rotation_deg - 0.7), 0.005);
  EXPECT_LT(std::abs(p.skew_deg - 0.2), 0.005);
  EXPECT_NEAR(p.k1, 0.00125, 0.1 * 0.00125);
  EXPECT_TRUE(result->k1_estimated);
  EXPECT_LT(result->rms_residual_px, 0.05);
  EXPECT_GT(result->std.um_per_px_x, 0.0);
  EXPECT_LT(result->std.um_per_px_x, 1e-4);
  for (const auto& w : result->warnings) ADD_FAILURE() << "unexpected warning: " << w;
}

TEST(PatternCalibration, StrongDistortionDoesNotBiasTheScale) {
  const std::uint64_t seed = 6;
  SCOPED_TRACE("seed " + std::to_string(seed));
  sim::SceneConfig scene = full_frame_scene();
  scene.camera.k1 = 0.005;  // the corners move by 2 px
  scene.camera.rotation_deg = -1.3;
  auto result = calibrate(views_of(scene, stage_positions(6, seed)), 640, 480, {});
  ASSERT_TRUE(result) << result.error().what();
  EXPECT_LT(std::abs(result->params.um_per_px_x / 3.08 - 1.0), 50e-6);
  EXPECT_LT(std::abs(result->params.um_per_px_y / 3.11 - 1.0), 50e-6);
  EXPECT_LT(std::abs(result->params.rotation_deg + 1.3), 0.005);
  EXPECT_NEAR(result->params.k1, 0.005, 0.1 * 0.005);
}

TEST(PatternCalibration, AStripWarnsThatDistortionAndPrincipalPointAreNotObservable) {
  const sim::SceneConfig scene;  // the default 619 × 75 strip
  const auto views = views_of(scene, {{0, 0}, {37, 3}, {-91, -4}});
  auto result = calibrate(views, 619, 75, CalibrationOptions{});
  ASSERT_TRUE(result) << result.error().what();
  bool principal_point = false;
  for (const auto& w : result->warnings) {
    principal_point |= w.find("principal point is not observable") != std::string::npos;
  }
  EXPECT_TRUE(principal_point);
  EXPECT_FALSE(result->principal_point_estimated);
  EXPECT_LT(std::abs(result->params.um_per_px_x / 3.08 - 1.0), 100e-6);
  EXPECT_LT(std::abs(result->params.rotation_deg), 0.01);
}

// A strip turned by 5 to 15° holds a few features of two to four rows, staggered: no feature has
// its neighbour along y in view, and the vectors between the rows (x - y, 2x - y, ...) lie within
// 30° of x. A second lattice direction was sought beyond 30° only, none was found, the view was
// taken for a single line, and each image indexed one row: "3 features on the lattice". The
// next feature along the strip can also be 2x - y away, a step the indexing did not take.
TEST(PatternCalibration, ARotatedStripOfStaggeredRowsIsIndexedWhole) {
  for (double rotation : {5.0, -10.0, 15.0}) {
    sim::SceneConfig scene;  // the default 619 × 75 strip
    scene.camera.rotation_deg = rotation;
    const auto views = views_of(scene, {{0, 0}, {37, 13}, {74, 26}});
    for (const auto& view : views) {
      const auto indexing = index_lattice(view.centres_px, 619, 75, view.name);
      ASSERT_TRUE(indexing) << "rotation " << rotation << ": " << indexing.error().what();
      EXPECT_EQ(indexing->points.size(), view.centres_px.size()) << "rotation " << rotation;
      EXPECT_TRUE(indexing->rejected_px.empty()) << "rotation " << rotation;
    }
    auto result = calibrate(views, 619, 75, CalibrationOptions{});
    ASSERT_TRUE(result) << result.error().what();
    EXPECT_LT(std::abs(result->params.um_per_px_x / 3.08 - 1.0), 100e-6) << rotation;
    EXPECT_LT(std::abs(result->params.rotation_deg - rotation), 0.005) << rotation;
  }
}

// The rotated strip's true centres with 0.005 px of noise, 40 draws: where the first fit (k1 and
// the principal point free) wandered off and k1 was then held, the refit started from that fit's
// translations and could diverge: um_per_px_y = -2984 on the 15° strip's detected centres, and
// -19027 on one of these draws (seed 22). It starts from the linear camera now.
TEST(PatternCalibration, TheRefitWithHeldParametersStartsFromTheLinearCamera) {
  sim::SceneConfig scene;  // the default 619 × 75 strip
  scene.camera.rotation_deg = 15.0;
  auto simulator = sim::CameraSimulator::create(scene);
  ASSERT_TRUE(simulator);
  Image image(simulator->width(), simulator->height());
  std::vector<std::vector<Vec2>> truths;
  for (const Vec2 stage : {Vec2{0, 0}, Vec2{37, 13}, Vec2{74, 26}}) {
    ASSERT_EQ(simulator->render(stage, {}, 0, image.view()), sim::RenderStatus::ok);
    std::vector<Vec2> centres;
    for (const auto& t : simulator->truth()) centres.push_back(t.centre_px);
    truths.push_back(centres);
  }
  const NormalSampler normal;
  int failed = 0;
  for (std::uint64_t seed = 1; seed <= 40; ++seed) {
    Xoshiro256pp rng(seed);
    std::vector<CalibrationView> views;
    for (std::size_t v = 0; v < truths.size(); ++v) {
      CalibrationView view{"frame" + std::to_string(v), {}, {}};
      for (const Vec2& c : truths[v]) {
        view.centres_px.push_back(c + Vec2{0.005 * normal(rng), 0.005 * normal(rng)});
      }
      views.push_back(std::move(view));
    }
    const auto result = calibrate(views, 619, 75, CalibrationOptions{});
    if (!result) {
      ++failed;
      ADD_FAILURE() << "seed " << seed << ": " << result.error().what();
      continue;
    }
    // Converged: within 4 of its own standard deviations of the truth.
    const CameraParams& p = result->params;
    EXPECT_LT(std::abs(p.um_per_px_x - 3.08), 4.0 * result->std.um_per_px_x) << "seed " << seed;
    EXPECT_LT(std::abs(p.rotation_deg - 15.0), 4.0 * result->std.rotation_deg) << "seed " << seed;
  }
  EXPECT_EQ(failed, 0);
}

TEST(PatternCalibration, ToleratesMissingFeaturesASpuriousBlobAndTheBorder) {
  const sim::SceneConfig scene = full_frame_scene();
  auto views = views_of(scene, stage_positions(3, 9));
  // Drop a few features and add a blob between two lattice sites.
  views[0].centres_px.erase(views[0].centres_px.begin() + 5);
  views[0].centres_px.erase(views[0].centres_px.begin() + 20);
  views[1].centres_px.push_back(views[1].centres_px[10] + Vec2{17.0, 11.0});
  auto result = calibrate(views, 640, 480, CalibrationOptions{});
  ASSERT_TRUE(result) << result.error().what();
  EXPECT_EQ(result->rejected, 1);
  EXPECT_LT(std::abs(result->params.um_per_px_x / 3.08 - 1.0), 100e-6);
}

// A view one feature high (a row) or one wide (a column), rotated, with square pixels; the
// stage moves across the line and along it between the views, keeping the line in view.
struct LineCase {
  const char* name;
  int width_px, height_px;
  std::vector<Vec2> stages;
  const char* warning;
};

TEST(PatternCalibration, ASingleRowOrColumnIsCalibratedWithSquarePixelsAndSaysSo) {
  const LineCase cases[] = {{"row",
                             619,
                             45,
                             {{0, 45}, {53, 55}, {-91, 62}},
                             "um_per_px_y and skew_deg are not "
                             "observable from a single row"},
                            {"column",
                             110,
                             480,
                             {{90, 0}, {130, 37}, {110, -61}},
                             "um_per_px_x and skew_deg are not "
                             "observable from a single column"}};
  for (const LineCase& c : cases) {
    SCOPED_TRACE(c.name);
    sim::SceneConfig scene;
    scene.camera.width_px = c.width_px;
    scene.camera.height_px = c.height_px;
    scene.camera.um_per_px_x = scene.camera.um_per_px_y = 3.08;
    scene.camera.rotation_deg = 0.3;
    const auto views = views_of(scene, c.stages);
    auto result = calibrate(views, c.width_px, c.height_px, CalibrationOptions{});
    ASSERT_TRUE(result) << result.error().what();
    const CameraParams& p = result->params;
    EXPECT_LT(std::abs(p.um_per_px_x / 3.08 - 1.0), 50e-6);
    EXPECT_EQ(p.um_per_px_y, p.um_per_px_x);
    EXPECT_EQ(p.skew_deg, 0.0);
    EXPECT_LT(std::abs(p.rotation_deg - 0.3), 0.005);
    EXPECT_LT(result->rms_residual_px, 0.05);
    EXPECT_GT(result->std.um_per_px_x, 0.0);
    bool warned = false;
    for (const auto& w : result->warnings) warned |= w.find(c.warning) != std::string::npos;
    EXPECT_TRUE(warned);
  }
}

TEST(PatternCalibration, TooFewFeaturesIsAnErrorNamingTheImage) {
  std::vector<CalibrationView> views{{"tiny.png", {{10, 10}, {88, 10}, {10, 47}}, {}}};
  auto result = calibrate(views, 619, 75, CalibrationOptions{});
  ASSERT_FALSE(result);
  EXPECT_NE(result.error().what().find("tiny.png: 3 features on the lattice: calibration needs at "
                                       "least 4, in a row, a column or a lattice"),
            std::string::npos)
      << result.error().what();
}

TEST(PatternCalibration, APitchThatDoesNotMatchTheLatticeIsAnError) {
  const auto views = views_of(sim::SceneConfig{}, {{0, 0}});
  CalibrationOptions options;
  options.pitch_x_um = 240;
  options.pitch_y_um = 240;
  auto result = calibrate(views, 619, 75, options);
  ASSERT_FALSE(result);
  EXPECT_NE(result.error().what().find("the pitch does not match the pattern's lattice"),
            std::string::npos)
      << result.error().what();
  options.pitch_y_um = -1;
  auto negative = calibrate(views, 619, 75, options);
  ASSERT_FALSE(negative);
  EXPECT_NE(negative.error().what().find("pitch_y_um -1.0: must be a number > 0"),
            std::string::npos)
      << negative.error().what();
}

}  // namespace
}  // namespace kiloservo::calib
