// SPDX-License-Identifier: MIT
// The kiloservo binary end to end: exit status, messages on stderr, and no half-written output.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace {

namespace fs = std::filesystem;

struct Outcome {
  int status;
  std::string out;
  std::string err;
};

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("kiloservo_cli_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  Outcome run(const std::string& args) const {
    const std::string cmd = std::string(KILOSERVO_BINARY_DIR) + "/kiloservo " + args + " >" +
                            path("stdout") + " 2>" + path("stderr");
    const int raw = std::system(cmd.c_str());
    Outcome r{WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, slurp(path("stdout")), slurp(path("stderr"))};
    fs::remove(path("stdout"));
    fs::remove(path("stderr"));
    return r;
  }
  static std::string slurp(const std::string& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }
  std::size_t files() const {
    return static_cast<std::size_t>(
        std::distance(fs::directory_iterator(dir_), fs::directory_iterator{}));
  }
  fs::path dir_;
};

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

TEST_F(Cli, ConfigPrintsAFileThatReadsBack) {
  const Outcome r = run("config");
  ASSERT_EQ(r.status, 0);
  std::ofstream(path("all.toml")) << r.out;
  EXPECT_EQ(run("config --config " + path("all.toml")).out, r.out);
}

}  // namespace
