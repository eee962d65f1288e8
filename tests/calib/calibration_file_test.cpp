// SPDX-License-Identifier: MIT
#include "kiloservo/calib/calibration_file.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace kiloservo::calib {
namespace {

const char* kGood = R"(um_per_px_x = 3.08
um_per_px_y = 3.1
rotation_deg = 0.5
skew_deg = 0.1
k1 = 0.001
principal_point_x = 310.0
principal_point_y = 36.5
rms_residual_px = 0.02
image_width_px = 619
image_height_px = 75
pitch_x_um = 240.0
pitch_y_um = 115.0
)";

TEST(CalibrationFile, WrittenThenReadGivesTheSameCamera) {
  Calibration c;
  c.params.um_per_px_x = 3.0812345678901234;
  c.params.um_per_px_y = 3.1;
  c.params.rotation_deg = -0.25;
  c.params.skew_deg = 0.125;
  c.params.k1 = -0.0021;
  c.params.principal_point_px = {300.5, 40.25};
  c.params.distortion_radius_px = TelecentricCamera::diagonal_radius_px(619, 75);
  c.image_width_px = 619;
  c.image_height_px = 75;
  c.rms_residual_px = 0.031;
  c.pitch_x_um = 240;
  c.pitch_y_um = 115;
  const auto path = (std::filesystem::temp_directory_path() / "kiloservo_calib_roundtrip.toml");
  ASSERT_TRUE(write_calibration(path.string(), c));
  auto read = read_calibration(path.string());
  std::filesystem::remove(path);
  ASSERT_TRUE(read) << read.error().what();
  EXPECT_EQ(read->params.um_per_px_x, c.params.um_per_px_x);
  EXPECT_EQ(read->params.k1, c.params.k1);
  EXPECT_EQ(read->params.principal_point_px, c.params.principal_point_px);
  EXPECT_EQ(read->params.distortion_radius_px, c.params.distortion_radius_px);
  EXPECT_EQ(read->image_width_px, 619);
  EXPECT_EQ(read->pitch_y_um, 115.0);
  EXPECT_EQ(read->rms_residual_px, 0.031);
}

TEST(CalibrationFile, ReadsTheDocumentedKeys) {
  auto c = parse_calibration(kGood, "calib.toml");
  ASSERT_TRUE(c) << c.error().what();
  EXPECT_EQ(c->params.um_per_px_y, 3.1);
  EXPECT_EQ(c->params.principal_point_px.y, 36.5);
}

TEST(CalibrationFile, EveryMissingKeyIsNamed) {
  auto c = parse_calibration("um_per_px_x = 3.0\n", "calib.toml");
  ASSERT_FALSE(c);
  const auto& m = c.error().messages();
  EXPECT_EQ(m.size(), 9u) << c.error().what();
  EXPECT_NE(c.error().what().find("calib.toml: missing key 'k1'"), std::string::npos);
  EXPECT_NE(c.error().what().find("calib.toml: missing key 'image_height_px'"), std::string::npos);
}

TEST(CalibrationFile, WrongTypesRangesAndUnknownKeysAreNamedWithTheirLine) {
  std::string text = kGood;
  text.replace(text.find("k1 = 0.001"), 10, "k1 = \"a\"");
  text.replace(text.find("um_per_px_y = 3.1"), 17, "um_per_px_y = -2");
  text.replace(text.find("image_width_px = 619"), 20, "image_width_px = 619.5");
  text += "scale = 1.0\n";
  auto c = parse_calibration(text, "calib.toml");
  ASSERT_FALSE(c);
  const std::string what = c.error().what();
  EXPECT_NE(what.find("calib.toml:5: k1 = \"a\": must be a number"), std::string::npos) << what;
  EXPECT_NE(what.find("calib.toml:2: um_per_px_y = -2: must be > 0"), std::string::npos) << what;
  EXPECT_NE(what.find("calib.toml:9: image_width_px = 619.5: must be an integer"),
            std::string::npos)
      << what;
  EXPECT_NE(what.find("calib.toml:13: unknown key 'scale'"), std::string::npos) << what;
  EXPECT_EQ(c.error().messages().size(), 4u) << what;
}

TEST(CalibrationFile, ValuesThatAreNotNumbersAndOddLinesAreRefusedWithTheirLine) {
  std::string text = kGood;
  text.replace(text.find("k1 = 0.001"), 10, "k1 = [0.001]");
  text.replace(text.find("skew_deg = 0.1"), 14, "skew_deg = 1979-05-27");
  text += "[*[\n\xc2\xa0x = 1\n";
  auto c = parse_calibration(text, "calib.toml");
  ASSERT_FALSE(c);
  const std::string what = c.error().what();
  EXPECT_NE(what.find("calib.toml:5: k1 = [0.001]: must be a number"), std::string::npos) << what;
  EXPECT_NE(what.find("calib.toml:4: skew_deg = 1979-05-27: must be a number"), std::string::npos)
      << what;
  EXPECT_NE(what.find("calib.toml:13: expected 'key = value', '[table]' or a comment"),
            std::string::npos)
      << what;
  EXPECT_NE(what.find("calib.toml:14: a control or non-ASCII character"), std::string::npos)
      << what;
}

TEST(CalibrationFile, ASyntaxErrorAndAMissingFileAreErrors) {
  EXPECT_FALSE(parse_calibration("um_per_px_x = = 3\n", "calib.toml"));
  auto missing = read_calibration("/nonexistent/dir/calib.toml");
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().what().find("calib.toml"), std::string::npos);
}

}  // namespace
}  // namespace kiloservo::calib
