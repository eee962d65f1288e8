// SPDX-License-Identifier: MIT
// The kiloservo binary end to end: exit status, messages on stderr, and no half-written output.
#include <filesystem>
#include <fstream>
#include <string>

#include "command_test.hpp"

namespace {

using kiloservo::testing::Outcome;
namespace fs = std::filesystem;

class Cli : public kiloservo::testing::CommandTest {};

std::size_t lines(const std::string& s) {
  std::size_t n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

TEST_F(Cli, RenderWritesTheImageAndTheTruth) {
  const Outcome r = run("render --out " + path("scene.png") + " --truth " + path("truth.csv"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("scene.png"), std::string::npos);
  EXPECT_TRUE(fs::exists(path("scene.png")));
  const std::string truth = slurp(path("truth.csv"));
  EXPECT_EQ(truth.substr(0, 4), "x,y\n");
  EXPECT_EQ(lines(truth), 17U);
}

TEST_F(Cli, BadConfigExitsTwoWithOneLinePerViolationAndWritesNothing) {
  std::ofstream(path("bad.toml")) << "[optics]\nblur_sigma_px = -1\n";
  const Outcome r = run("render --config " + path("bad.toml") + " --out " + path("scene.png") +
                        " --truth " + path("truth.csv"));
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(lines(r.err), 1U) << r.err;
  EXPECT_NE(r.err.find("optics.blur_sigma_px = -1: must be in [0, 20]"), std::string::npos)
      << r.err;
  EXPECT_EQ(files(), 1U);  // only bad.toml
}

TEST_F(Cli, UnwritableOutputExitsTwoAndLeavesNoTruthBehind) {
  const Outcome r = run("render --out " + path("scene.bmp") + " --truth " + path("truth.csv"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("must end in .pgm or .png"), std::string::npos) << r.err;
  EXPECT_EQ(files(), 0U);
}

TEST_F(Cli, UnknownFlagAndMissingSubcommandExitTwo) {
  EXPECT_EQ(run("render --out x.png --bogus 3").status, 2);
  EXPECT_EQ(run("").status, 2);
  EXPECT_EQ(run("render --x-um abc --out " + path("a.png")).status, 2);
}

// The loop's settings are checked before any camera opens: one line naming the option, value
// and range, exit 2, and no report directory.
TEST_F(Cli, RunRefusesAnOutOfRangeSettingBeforeStarting) {
  const Outcome r = run("run --duration 1 --poll-us 2000 --report " + path("report"));
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(lines(r.err), 1U) << r.err;
  EXPECT_NE(r.err.find("--poll-us"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("2000"), std::string::npos) << r.err;
  EXPECT_EQ(files(), 0U);
}

TEST_F(Cli, ConfigPrintsAFileThatReadsBack) {
  const Outcome r = run("config");
  ASSERT_EQ(r.status, 0);
  std::ofstream(path("all.toml")) << r.out;
  EXPECT_EQ(run("config --config " + path("all.toml")).out, r.out);
}

}  // namespace
