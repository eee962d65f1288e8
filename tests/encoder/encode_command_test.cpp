// SPDX-License-Identifier: MIT
// kiloservo calibrate and kiloservo encode end to end: output columns, exit status, messages.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "command_test.hpp"

namespace {

namespace fs = std::filesystem;

using kiloservo::testing::Outcome;

class EncodeCommand : public kiloservo::testing::CommandTest {
 protected:
  // Frames of the default scene moving at 20 mm/s along x.
  std::string sequence(int frames) const {
    std::string list;
    for (int k = 0; k < frames; ++k) {
      const std::string image = path("frame" + std::to_string(k) + ".png");
      const Outcome r = run("render --x-um " + std::to_string(20 * k) +
                            " --vx-um-s 20000 --frame " + std::to_string(k) + " --out " + image);
      EXPECT_EQ(r.status, 0) << r.err;
      list += " " + image;
    }
    return list;
  }
};

std::size_t lines(const std::string& s) {
  std::size_t n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

// encode's rows after the header: frame k at (20 k, 0) µm within 0.1 µm, status ok; how many.
int expect_steps_of_20_um_along_x(const std::string& out) {
  std::istringstream rows(out);
  std::string row;
  std::getline(rows, row);
  int k = 0;
  for (; std::getline(rows, row); ++k) {
    const auto c1 = row.find(','), c2 = row.find(',', c1 + 1), c3 = row.find(',', c2 + 1);
    EXPECT_NEAR(std::stod(row.substr(c1 + 1, c2 - c1 - 1)), 20.0 * k, 0.1) << row;
    EXPECT_NEAR(std::stod(row.substr(c2 + 1, c3 - c2 - 1)), 0.0, 0.1) << row;
    EXPECT_EQ(row.substr(c3 + 1), "ok") << row;
  }
  return k;
}

TEST_F(EncodeCommand, CalibrateWritesTheFileThatEncodeReads) {
  const std::string images = sequence(4);
  const Outcome c = run("calibrate --pitch-um 240 115" + images + " --out " + path("calib.toml"));
  ASSERT_EQ(c.status, 0) << c.err;
  for (const char* key : {"um_per_px_x", "um_per_px_y", "rotation_deg", "skew_deg", "k1",
                          "principal_point_x", "principal_point_y", "rms_residual_px"}) {
    EXPECT_NE(c.out.find(std::string(key) + " = "), std::string::npos) << key;
  }
  EXPECT_NE(c.err.find("warning: the principal point is not observable"), std::string::npos)
      << c.err;
  ASSERT_TRUE(fs::exists(path("calib.toml")));
  const Outcome e = run("encode --calib " + path("calib.toml") + images);
  ASSERT_EQ(e.status, 0) << e.err;
  EXPECT_EQ(e.out.substr(0, 23), "image,x_um,y_um,status\n");
  EXPECT_EQ(lines(e.out), 5u) << e.out;
  expect_steps_of_20_um_along_x(e.out);
}

// The pitch as two words or as one with a comma, the way a user may type a pair; three values,
// or one, are refused with exit 2.
TEST_F(EncodeCommand, ThePitchIsTwoNumbersWithASpaceOrAComma) {
  const std::string images = sequence(3);
  const Outcome spaced = run("calibrate --pitch-um 240 115" + images);
  ASSERT_EQ(spaced.status, 0) << spaced.err;
  const Outcome comma = run("calibrate --pitch-um 240,115" + images);
  ASSERT_EQ(comma.status, 0) << comma.err;
  EXPECT_EQ(comma.out, spaced.out);
  const Outcome encoded = run("encode --pitch-um 240,115" + images);
  ASSERT_EQ(encoded.status, 0) << encoded.err;
  EXPECT_EQ(expect_steps_of_20_um_along_x(encoded.out), 3);
  for (const char* pitch : {"240,115,3", "240"}) {
    const Outcome bad = run(std::string("calibrate --pitch-um ") + pitch + images);
    EXPECT_EQ(bad.status, 2) << pitch;
    EXPECT_NE(bad.err.find("--pitch-um"), std::string::npos) << bad.err;
    EXPECT_EQ(lines(bad.err), 1u) << bad.err;
  }
}

// --config gives encode the scene's camera (without --calib) and the detector's [detect] gates:
// frames of a camera turned by 10° encode with it, and an expected box that no feature has
// leaves the encoder without features.
TEST_F(EncodeCommand, TakesTheCameraAndTheDetectorFromTheConfigFile) {
  const std::string config = path("turned.toml");
  std::ofstream(config) << "[camera]\nrotation_deg = 10\n";
  std::string images;
  for (int k = 0; k < 3; ++k) {
    const std::string image = path("turned" + std::to_string(k) + ".png");
    ASSERT_EQ(run("render --config " + config + " --x-um " + std::to_string(20 * k) + " --frame " +
                  std::to_string(k) + " --out " + image)
                  .status,
              0);
    images += " " + image;
  }
  const Outcome e = run("encode --config " + config + images);
  ASSERT_EQ(e.status, 0) << e.err;
  expect_steps_of_20_um_along_x(e.out);
  std::ofstream(config) << "[camera]\nrotation_deg = 10\n[detect]\nexpected_width_px = 40\n";
  const Outcome none = run("encode --config " + config + images);
  ASSERT_EQ(none.status, 0) << none.err;
  EXPECT_EQ(none.out.find(",ok\n"), std::string::npos) << none.out;
}

TEST_F(EncodeCommand, APitchThatDoesNotMatchIsExitTwoWithOneLine) {
  const std::string images = sequence(1);
  const Outcome r = run("calibrate --pitch-um 240 240" + images + " --out " + path("c.toml"));
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(lines(r.err), 1u) << r.err;
  EXPECT_NE(r.err.find("the pitch does not match the pattern's lattice"), std::string::npos);
  EXPECT_FALSE(fs::exists(path("c.toml")));
}

TEST_F(EncodeCommand, TooFewFeaturesIsExitTwoNamingTheImage) {
  // A 150 px wide crop of the scene holds only one column of complete features.
  std::ofstream(path("narrow.toml")) << "[camera]\nwidth_px = 150\n";
  ASSERT_EQ(run("render --config " + path("narrow.toml") + " --out " + path("narrow.png")).status,
            0);
  const Outcome r = run("calibrate --pitch-um 240 115 " + path("narrow.png"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("narrow.png: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("calibration needs at least 4, in a row, a column or a lattice"),
            std::string::npos)
      << r.err;
}

TEST_F(EncodeCommand, AStripOfOneRowCalibratesWithAWarningAndEncodes) {
  // 45 px high: one row of complete features, the rows above and below cut by the border.
  std::ofstream(path("row.toml")) << "[camera]\nheight_px = 45\n";
  std::string images;
  for (int k = 0; k < 4; ++k) {
    const std::string image = path("row" + std::to_string(k) + ".png");
    const Outcome r =
        run("render --config " + path("row.toml") + " --x-um " + std::to_string(20 * k) +
            " --y-um 60 --vx-um-s 20000 --frame " + std::to_string(k) + " --out " + image);
    ASSERT_EQ(r.status, 0) << r.err;
    images += " " + image;
  }
  const Outcome c = run("calibrate --pitch-um 240 115" + images + " --out " + path("row.cal"));
  ASSERT_EQ(c.status, 0) << c.err;
  EXPECT_NE(c.err.find("warning: um_per_px_y and skew_deg are not observable from a single row"),
            std::string::npos)
      << c.err;
  const Outcome e = run("encode --calib " + path("row.cal") + images);
  ASSERT_EQ(e.status, 0) << e.err;
  EXPECT_EQ(expect_steps_of_20_um_along_x(e.out), 4);
}

TEST_F(EncodeCommand, ACalibrationFileWithAMissingOrWrongKeyIsExitTwo) {
  const std::string images = sequence(2);
  std::ofstream(path("bad.toml")) << "um_per_px_x = 3.08\num_per_px_y = \"x\"\n";
  const Outcome r = run("encode --calib " + path("bad.toml") + images);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("bad.toml: missing key 'k1'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("bad.toml:2: um_per_px_y = \"x\": must be a number"), std::string::npos)
      << r.err;
  EXPECT_TRUE(r.out.empty());
}

}  // namespace
