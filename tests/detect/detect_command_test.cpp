// SPDX-License-Identifier: MIT
// `kiloservo detect` end to end: the binary on files, its exit status and its one-line messages.
#include <sys/wait.h>
#include "command_test.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace {

namespace fs = std::filesystem;

using CommandResult = kiloservo::testing::Outcome;

class DetectCommand : public kiloservo::testing::CommandTest {};

TEST_F(DetectCommand, PrintsTheDesignsCsvForARenderedImage) {
  const std::string image = (dir_ / "frame.png").string();
  ASSERT_EQ(run("render --out " + image).status, 0);
  const CommandResult r = run("detect " + image);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out.rfind("image,index,x,y,width,height,quality\n", 0), 0u);
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 17);  // header + 16 features
}

TEST_F(DetectCommand, WritesAnOverlayAndJson) {
  const std::string image = (dir_ / "frame.pgm").string();
  ASSERT_EQ(run("render --out " + image).status, 0);
  const CommandResult r =
      run("detect " + image + " --method paper --format json --repeat 3 --overlay " +
          (dir_ / "overlay.png").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("\"method\": \"paper\""), std::string::npos);
  EXPECT_TRUE(fs::exists(dir_ / "overlay.png"));
}

// Blobs of 4 x 4 px pass the size gates, but their edges are too short for the edge windows: not
// reported, and said so (an empty list alone would look like an image without features).
TEST_F(DetectCommand, SaysWhenBlobsCouldNotBeFitted) {
  const std::string config = (dir_ / "tiny.toml").string();
  std::ofstream(config) << "[camera]\nwidth_px = 200\nheight_px = 100\n[pattern]\n"
                           "feature_width_um = 12.32\nfeature_height_um = 12.32\n"
                           "pitch_x_um = 43.12\npitch_y_um = 43.12\n";
  const std::string image = (dir_ / "tiny.png").string();
  ASSERT_EQ(run("render --config " + config + " --out " + image).status, 0);
  const CommandResult r = run("detect " + image);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, "image,index,x,y,width,height,quality\n");
  EXPECT_NE(r.err.find("passed the size gates but their edges could not be fitted"),
            std::string::npos)
      << r.err;
}

// --config's [detect] sets the gates: an expected box of 40 px refuses the default's 72 px
// features (size gate), and a bad value is an error before any image is read.
TEST_F(DetectCommand, TakesTheDetectorsGatesFromTheConfigFile) {
  const std::string image = (dir_ / "frame.png").string();
  ASSERT_EQ(run("render --out " + image).status, 0);
  const std::string config = (dir_ / "detect.toml").string();
  std::ofstream(config) << "[detect]\nexpected_width_px = 40\n";
  const CommandResult narrow = run("detect " + image + " --config " + config);
  ASSERT_EQ(narrow.status, 0) << narrow.err;
  EXPECT_EQ(narrow.out, "image,index,x,y,width,height,quality\n");
  std::ofstream(config) << "[detect]\nexpected_width_px = 72\n";
  const CommandResult right = run("detect " + image + " --config " + config);
  ASSERT_EQ(right.status, 0) << right.err;
  EXPECT_EQ(std::count(right.out.begin(), right.out.end(), '\n'), 17);
  std::ofstream(config) << "[detect]\nmin_fill = 2\n";
  const CommandResult bad = run("detect " + image + " --config " + config);
  EXPECT_EQ(bad.status, 2);
  EXPECT_EQ(bad.err,
            "kiloservo detect: " + config + ":2: detect.min_fill = 2: must be in [0, 1]\n");
}

// Too little contrast for features: an empty list, exit 0, and a line that says why, with the
// frame's figures and the gate's.
TEST_F(DetectCommand, SaysWhenTheContrastIsTooLowForFeatures) {
  const std::string config = (dir_ / "dim.toml").string();
  std::ofstream(config) << "[pattern]\nfeature_grey = 46.0\n";  // 6 grey over the substrate
  const std::string image = (dir_ / "dim.png").string();
  ASSERT_EQ(run("render --config " + config + " --out " + image).status, 0);
  const CommandResult r = run("detect " + image);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, "image,index,x,y,width,height,quality\n");
  EXPECT_NE(r.err.find("dim.png: no features: Otsu's two grey classes are "), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("(features need 4.0 grey and 4.00 times)"), std::string::npos) << r.err;
}

// The JSON gives each feature's measured blur, a figure of focus: the default scene's σ 0.8 px.
TEST_F(DetectCommand, JsonGivesEachFeaturesBlur) {
  const std::string image = (dir_ / "frame.png").string();
  ASSERT_EQ(run("render --out " + image).status, 0);
  const CommandResult r = run("detect " + image + " --format json");
  ASSERT_EQ(r.status, 0) << r.err;
  std::size_t found = 0;
  for (std::size_t at = r.out.find("\"blur_px\": "); at != std::string::npos;
       at = r.out.find("\"blur_px\": ", at + 1)) {
    const double blur = std::stod(r.out.substr(at + 11, 12));
    EXPECT_NEAR(blur, 0.8, 0.08);
    ++found;
  }
  EXPECT_EQ(found, 16u);
}

TEST_F(DetectCommand, JsonSaysWhetherTheThresholdFollowedTheShading) {
  const std::string even = (dir_ / "even.png").string();
  const std::string shaded = (dir_ / "shaded.png").string();
  const std::string config = (dir_ / "shaded.toml").string();
  std::ofstream(config) << "[optics]\nvignetting = 0.6\n";
  ASSERT_EQ(run("render --out " + even).status, 0);
  ASSERT_EQ(run("render --config " + config + " --out " + shaded).status, 0);
  for (const auto& [image, expected] : {std::pair{even, "false"}, std::pair{shaded, "true"}}) {
    const CommandResult r = run("detect " + image + " --format json");
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find(std::string("\"shaded\": ") + expected), std::string::npos) << r.out;
  }
}

TEST_F(DetectCommand, RejectsANonImageFileWithOneLineAndExitTwo) {
  const fs::path bogus = dir_ / "notes.png";
  std::ofstream(bogus) << "not an image\n";
  const CommandResult r = run("detect " + bogus.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find(bogus.string()), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());
}

TEST_F(DetectCommand, RejectsAOnePixelImage) {
  const fs::path tiny = dir_ / "tiny.pgm";
  std::ofstream(tiny, std::ios::binary) << "P5\n1 1\n255\n" << static_cast<char>(7);
  const CommandResult r = run("detect " + tiny.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("1 x 1 px: must be at least 3 x 3 px"), std::string::npos) << r.err;
}

TEST_F(DetectCommand, RejectsAnUnknownMethod) {
  const CommandResult r = run("detect x.png --method magic");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("magic"), std::string::npos) << r.err;
}

}  // namespace
