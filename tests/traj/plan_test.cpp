// SPDX-License-Identifier: MIT
// `kiloservo plan` through its library function, and once through the built binary.
#include "kiloservo/traj/plan.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "kiloservo/io/csv.hpp"

namespace kiloservo::traj {
namespace {

constexpr const char* kPoints = "t,position,velocity\n0,0,240\n1,250,240\n2,470,240\n3,735,240\n";

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

TEST(Plan, SamplesTheTrajectoryAtTheRequestedTimes) {
  PlanOptions options;
  options.at_s = {0.0, 1.0, 2.5};
  auto out = run_plan(kPoints, options);
  ASSERT_TRUE(out) << out.error().what();
  const auto l = lines(out->csv);
  ASSERT_EQ(l.size(), 4U);
  EXPECT_EQ(l[0], "t,position,velocity,acceleration,jerk");
  EXPECT_EQ(l[1].substr(0, 8), "0,0,240,");
  auto table = io::parse_csv(out->csv, "out");
  ASSERT_TRUE(table);
  EXPECT_NEAR(*table->rows[1].cells[1], 250.0, 1e-9);
  EXPECT_NEAR(*table->rows[1].cells[2], 240.0, 1e-9);
}

TEST(Plan, DefaultRateIsOneKilohertzOverTheSpan) {
  auto out = run_plan(kPoints, PlanOptions{});
  ASSERT_TRUE(out);
  EXPECT_EQ(lines(out->csv).size(), 1U + 3001U);
  EXPECT_TRUE(out->warnings.empty());
  PlanOptions options;
  options.rate_hz = 2.0;
  EXPECT_EQ(lines(run_plan(kPoints, options)->csv).size(), 1U + 7U);
}

TEST(Plan, SegmentsAndQuinticMeetTheVelocities) {
  for (const auto method : {PlanMethod::kSegments, PlanMethod::kQuintic}) {
    PlanOptions options;
    options.method = method;
    options.at_s = {1.0, 2.0};
    auto out = run_plan(kPoints, options);
    ASSERT_TRUE(out) << out.error().what();
    auto table = io::parse_csv(out->csv, "out");
    ASSERT_TRUE(table);
    EXPECT_NEAR(*table->rows[0].cells[2], 240.0, 1e-9);
    EXPECT_NEAR(*table->rows[1].cells[1], 470.0, 1e-9);
  }
}

TEST(Plan, EmptyCellLeavesTheDerivativeFree) {
  auto out = run_plan("t,position,velocity,acceleration\n0,0,1,\n1,1,,\n2,4,,2\n", {});
  ASSERT_TRUE(out) << out.error().what();
}

// Thirty unevenly spaced points near constant speed (placement errors of a few µm): the degree-59
// polynomial meets them all and swings by orders of magnitude between them; quintic segments do
// not.
TEST(Plan, WarnsWhenTheSinglePolynomialSwingsBetweenItsPoints) {
  std::string csv = "t,position,velocity\n";
  double t = 0.0;
  for (int k = 0; k < 30; ++k) {
    csv += std::to_string(t) + "," + std::to_string(20000.0 * t + 3.0 * std::sin(k)) + ",20000\n";
    t += k % 3 == 0 ? 0.004 : 0.013;
  }
  PlanOptions options;
  options.at_s = {0.0};
  auto single = run_plan(csv, options);
  ASSERT_TRUE(single) << single.error().what();
  ASSERT_EQ(single->warnings.size(), 1U);
  EXPECT_NE(single->warnings[0].find("swings between the via points"), std::string::npos)
      << single->warnings[0];
  options.method = PlanMethod::kQuintic;
  auto quintic = run_plan(csv, options);
  ASSERT_TRUE(quintic) << quintic.error().what();
  EXPECT_TRUE(quintic->warnings.empty());
  // Evenly spaced and few, the polynomial stays with its points: no warning.
  options.method = PlanMethod::kSingle;
  EXPECT_TRUE(run_plan(kPoints, options)->warnings.empty());
}

TEST(Plan, ReportsEveryViolationWithFileAndLine) {
  PlanOptions options;
  options.points_path = "points.csv";
  options.at_s = {0.5, 9.0};
  auto out = run_plan("t,position,velocity\n0,0,240\n1,250,240\n1,470,\n3,nan,\n", options);
  ASSERT_FALSE(out);
  const auto& m = out.error().messages();
  ASSERT_EQ(m.size(), 3U) << out.error().what();
  EXPECT_EQ(m[0], "points.csv:4: via point 2: time 1.0 is not after time 1.0 of point 1");
  EXPECT_EQ(m[1], "points.csv:5: via point 3: position nan is not finite");
  EXPECT_EQ(m[2], "--at 9.0: outside the span [0.0, 3.0] of the via points");
}

TEST(Plan, ReportsBadCellsAndColumns) {
  PlanOptions options;
  options.points_path = "p.csv";
  auto bad_cell = run_plan("t,position\n0,abc\n1,2,3\n", options);
  ASSERT_FALSE(bad_cell);
  ASSERT_EQ(bad_cell.error().messages().size(), 2U);
  EXPECT_EQ(bad_cell.error().messages()[0], "p.csv:2: column 2 (position): 'abc' is not a number");
  EXPECT_EQ(bad_cell.error().messages()[1],
            "p.csv:3: 3 cells, but the header names only 2 columns");
  auto bad_header = run_plan("time,position,jerk\n0,1,2\n", options);
  ASSERT_FALSE(bad_header);
  EXPECT_EQ(bad_header.error().messages()[0],
            "p.csv: header: unknown column 'time' (the columns are t, position and optionally "
            "velocity, acceleration)");
  auto rate = run_plan(kPoints, PlanOptions{"p.csv", PlanMethod::kSingle, -1.0, {}, {}});
  ASSERT_FALSE(rate);
  EXPECT_EQ(rate.error().what(), "--rate -1.0: must be a finite rate > 0 Hz");
  EXPECT_FALSE(parse_plan_method("spline"));
}

TEST(Plan, WritesThePlotOnlyOnSuccess) {
  const auto dir = std::filesystem::temp_directory_path() / "kiloservo_plan_test";
  std::filesystem::create_directories(dir);
  PlanOptions options;
  options.plot_path = (dir / "plan.png").string();
  std::filesystem::remove(options.plot_path);
  ASSERT_FALSE(run_plan("t,position\n0,0\n0,1\n", options));
  EXPECT_FALSE(std::filesystem::exists(options.plot_path));
  ASSERT_TRUE(run_plan(kPoints, options));
  ASSERT_TRUE(std::filesystem::exists(options.plot_path));
  std::ifstream png(options.plot_path, std::ios::binary);
  char magic[4] = {};
  png.read(magic, 4);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp-"), std::string::npos);
  }
  std::filesystem::remove_all(dir);
}

TEST(Plan, BinaryExitsWithTwoOnABadCsv) {
  const std::string binary = std::string(KILOSERVO_BINARY_DIR) + "/kiloservo";
  if (!std::filesystem::exists(binary)) GTEST_SKIP() << "kiloservo not built";
  const auto dir = std::filesystem::temp_directory_path() / "kiloservo_plan_cli_test";
  std::filesystem::create_directories(dir);
  const auto csv = dir / "bad.csv";
  std::ofstream(csv) << "t,position\n0,0\n0,1\n";
  const auto plot = dir / "out.png";
  const std::string command =
      binary + " plan " + csv.string() + " --plot " + plot.string() + " > /dev/null 2>&1";
  const int status = std::system(command.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 2);
  EXPECT_FALSE(std::filesystem::exists(plot));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace kiloservo::traj
