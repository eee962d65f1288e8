// SPDX-License-Identifier: MIT
// `kiloservo detect` end to end: the binary on files, its exit status and its one-line messages.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace {

namespace fs = std::filesystem;

struct CommandResult {
  int status;
  std::string out;
  std::string err;
};

CommandResult run(const std::string& args, const fs::path& dir) {
  const fs::path out = dir / "stdout.txt", err = dir / "stderr.txt";
  const std::string command = std::string(KILOSERVO_BINARY_DIR) + "/kiloservo " + args + " >" +
                              out.string() + " 2>" + err.string();
  const int raw = std::system(command.c_str());
  const auto slurp = [](const fs::path& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, slurp(out), slurp(err)};
}

class DetectCommand : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        fs::temp_directory_path() /
        ("kiloservo_detect_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
         "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(DetectCommand, PrintsTheDesignsCsvForARenderedImage) {
  const std::string image = (dir_ / "frame.png").string();
  ASSERT_EQ(run("render --out " + image, dir_).status, 0);
  const CommandResult r = run("detect " + image, dir_);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out.rfind("image,index,x,y,width,height,quality\n", 0), 0u);
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 17);  // header + 16 features
}

TEST_F(DetectCommand, WritesAnOverlayAndJson) {
  const std::string image = (dir_ / "frame.pgm").string();
  ASSERT_EQ(run("render --out " + image, dir_).status, 0);
  const CommandResult r =
      run("detect " + image + " --method paper --format json --repeat 3 --overlay " +
              (dir_ / "overlay.png").string(),
          dir_);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("\"method\": \"paper\""), std::string::npos);
  EXPECT_TRUE(fs::exists(dir_ / "overlay.png"));
}

TEST_F(DetectCommand, RejectsANonImageFileWithOneLineAndExitTwo) {
  const fs::path bogus = dir_ / "notes.png";
  std::ofstream(bogus) << "not an image\n";
  const CommandResult r = run("detect " + bogus.string(), dir_);
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find(bogus.string()), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());
}

TEST_F(DetectCommand, RejectsAOnePixelImage) {
  const fs::path tiny = dir_ / "tiny.pgm";
  std::ofstream(tiny, std::ios::binary) << "P5\n1 1\n255\n" << static_cast<char>(7);
  const CommandResult r = run("detect " + tiny.string(), dir_);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("1 x 1 px: must be at least 3 x 3 px"), std::string::npos) << r.err;
}

TEST_F(DetectCommand, RejectsAnUnknownMethod) {
  const CommandResult r = run("detect x.png --method magic", dir_);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("magic"), std::string::npos) << r.err;
}

}  // namespace
