// SPDX-License-Identifier: MIT
#include "kiloservo/config.hpp"

#include <gtest/gtest.h>

namespace kiloservo {
namespace {

TEST(Config, DefaultIsDesignDefaultScene) {
  auto c = load_config();
  ASSERT_TRUE(c) << c.error().what();
  const auto& s = c->scene;
  EXPECT_EQ(s.camera.width_px, 619);
  EXPECT_EQ(s.camera.height_px, 75);
  EXPECT_EQ(s.camera.fps, 1000.0);
  EXPECT_EQ(s.camera.um_per_px_x, 3.08);
  EXPECT_EQ(s.camera.um_per_px_y, 3.08);
  EXPECT_EQ(s.pattern.feature_width_um, 220.0);
  EXPECT_EQ(s.pattern.feature_height_um, 80.0);
  EXPECT_EQ(s.pattern.background_grey, 40.0);
  EXPECT_EQ(s.pattern.feature_grey, 200.0);
  EXPECT_EQ(s.pattern.pitch_x_um, 240.0);
  EXPECT_EQ(s.pattern.pitch_y_um, 115.0);
  EXPECT_EQ(s.optics.blur_sigma_px, 0.8);
  EXPECT_EQ(s.sensor.read_noise_grey, 2.0);
  EXPECT_EQ(s.camera.exposure_s, 100e-6);
  EXPECT_EQ(c->stage.x.mass_kg, 2.0);
  EXPECT_EQ(c->stage.y.mass_kg, 1.0);
  EXPECT_EQ(c->stage.x.viscous_n_s_per_m, 5.0);
  EXPECT_EQ(c->stage.y.coulomb_n, 0.3);
  EXPECT_EQ(c->stage.x.force_limit_n, 40.0);
  EXPECT_EQ(c->task.mode, "constant-velocity");
  EXPECT_EQ(c->task.velocity_um_s, 20000.0);
}

TEST(Config, AFileOverridesOnlyWhatItNames) {
  auto c = parse_config("[optics]\nblur_sigma_px = 1.5\n[stage]\ny_mass_kg = 3\n", "f.toml");
  ASSERT_TRUE(c) << c.error().what();
  EXPECT_EQ(c->scene.optics.blur_sigma_px, 1.5);
  EXPECT_EQ(c->stage.y.mass_kg, 3.0);
  EXPECT_EQ(c->stage.x.mass_kg, 2.0);
  EXPECT_EQ(c->scene.camera.width_px, 619);
}

// The detector's gates and windows: [detect], with the ranges validate() checks.
TEST(Config, TheDetectorSectionSetsItsGatesWithTheirRanges) {
  auto c = parse_config("[detect]\nmin_fill = 0.3\nexpected_width_px = 71\n", "f.toml");
  ASSERT_TRUE(c) << c.error().what();
  EXPECT_EQ(c->detect.min_fill, 0.3);
  EXPECT_EQ(c->detect.expected_width_px, 71);
  EXPECT_EQ(c->detect.max_quality_px, detect::DetectorConfig{}.max_quality_px);
  auto bad = parse_config("[detect]\nedge_window_px = 0\nmax_features = 0\n", "f.toml");
  ASSERT_FALSE(bad);
  ASSERT_EQ(bad.error().messages().size(), 2U) << bad.error().what();
  EXPECT_EQ(bad.error().messages()[0], "f.toml:2: detect.edge_window_px = 0: must be in [1, 8]");
  EXPECT_EQ(bad.error().messages()[1],
            "f.toml:3: detect.max_features = 0: must be in [1, 1048576]");
  // A rule across keys: the largest edge window may not be below the smallest.
  auto crossed = parse_config("[detect]\nedge_window_px = 3\nmax_edge_window_px = 2\n", "f.toml");
  ASSERT_FALSE(crossed);
  ASSERT_EQ(crossed.error().messages().size(), 1U) << crossed.error().what();
  EXPECT_EQ(crossed.error().messages()[0],
            "f.toml: detect: max_edge_window_px = 2.0: must be at least edge_window_px (3.0)");
}

TEST(Config, EveryErrorNamesKeyValueAndRule) {
  auto c = parse_config(
      "[camera]\nwidth_px = 0\nfps = \"fast\"\n[task]\nmode = \"zigzag\"\n[pattern]\npich_x_um = "
      "3\n",
      "f.toml");
  ASSERT_FALSE(c);
  const auto& m = c.error().messages();
  ASSERT_EQ(m.size(), 4U) << c.error().what();
  EXPECT_EQ(m[0], "f.toml:2: camera.width_px = 0: must be in [8, 16384]");
  EXPECT_EQ(m[1], "f.toml:3: camera.fps = \"fast\": must be a number");
  EXPECT_EQ(
      m[2],
      "f.toml:5: task.mode = \"zigzag\": must be one of \"constant-velocity\", \"stop-and-go\"");
  EXPECT_EQ(m[3], "f.toml:7: unknown key 'pattern.pich_x_um' (did you mean 'pattern.pitch_x_um'?)");
}

TEST(Config, CrossFieldRulesAreChecked) {
  auto c =
      parse_config("[pattern]\nfeature_height_um = 120\n[camera]\nexposure_s = 0.002\n", "f.toml");
  ASSERT_FALSE(c);
  const std::string all = c.error().what();
  EXPECT_NE(all.find("f.toml: pattern.feature_height_um = 120.0: must be less than "
                     "pattern.pitch_y_um = 115.0"),
            std::string::npos)
      << all;
  EXPECT_NE(all.find("camera.exposure_s = 0.002: must not exceed the frame period"),
            std::string::npos)
      << all;
}

TEST(Config, TheDefaultFileReadsBackToTheDefault) {
  auto c = load_config();
  ASSERT_TRUE(c);
  const std::string text = to_toml(*c);
  auto back = parse_config(text, "dump");
  ASSERT_TRUE(back) << back.error().what();
  EXPECT_EQ(to_toml(*back), text);
}

TEST(Config, MissingFileIsAnError) {
  auto c = load_config("/nonexistent/kiloservo.toml");
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().what().find("/nonexistent/kiloservo.toml: cannot open"), std::string::npos);
}

}  // namespace
}  // namespace kiloservo

namespace kiloservo {
namespace {

TEST(Config, BarrelDistortionThatFoldsInsideTheImageIsRejected) {
  auto c = parse_config("[camera]\nk1 = -0.2\n", "f.toml");
  ASSERT_FALSE(c);
  EXPECT_NE(
      c.error().what().find("f.toml: camera.k1 = -0.2: barrel distortion this strong folds over"),
      std::string::npos)
      << c.error().what();
  EXPECT_TRUE(parse_config("[camera]\nk1 = -0.05\n", "f.toml"));
}

}  // namespace
}  // namespace kiloservo
