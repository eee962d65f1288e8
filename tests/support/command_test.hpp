// SPDX-License-Identifier: MIT
// CommandTest: a GoogleTest fixture that runs the built `kiloservo` binary end to end, in a
// fresh temporary folder per test, and captures its exit status, stdout and stderr.
#pragma once

#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>

namespace kiloservo::testing {

struct Outcome {
  int status;  // the exit status, or -1 when the program did not exit normally
  std::string out;
  std::string err;
};

class CommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() /
           ("kiloservo_" + std::string(info->test_suite_name()) + "_" + info->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  [[nodiscard]] std::string path(const std::string& name) const { return (dir_ / name).string(); }

  // Runs `kiloservo ARGS`; its output goes to files outside the test's folder.
  [[nodiscard]] Outcome run(const std::string& args) const {
    const std::string out = dir_.string() + ".stdout";
    const std::string err = dir_.string() + ".stderr";
    const std::string cmd =
        std::string(KILOSERVO_BINARY_DIR) + "/kiloservo " + args + " >" + out + " 2>" + err;
    const int raw = std::system(cmd.c_str());
    Outcome r{WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, slurp(out), slurp(err)};
    std::filesystem::remove(out);
    std::filesystem::remove(err);
    return r;
  }

  [[nodiscard]] static std::string slurp(const std::string& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }

  // How many entries the test's folder holds (a failed command must leave nothing behind).
  [[nodiscard]] std::size_t files() const {
    return static_cast<std::size_t>(std::distance(std::filesystem::directory_iterator(dir_),
                                                  std::filesystem::directory_iterator{}));
  }

  std::filesystem::path dir_;
};

}  // namespace kiloservo::testing
