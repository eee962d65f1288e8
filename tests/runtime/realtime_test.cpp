// SPDX-License-Identifier: MIT
#include "kiloservo/runtime/realtime.hpp"

#include <gtest/gtest.h>

#include <thread>

namespace kiloservo::runtime {
namespace {

TEST(Realtime, NothingAskedNothingDone) {
  const auto r = apply_realtime({});
  EXPECT_TRUE(r.active.empty());
  EXPECT_TRUE(r.warnings.empty());
}

TEST(Realtime, ACpuThatDoesNotExistIsAWarningNotAFailure) {
  RealtimeSettings s;
  s.cpu = 4096;
  std::thread t([&] {
    const auto r = apply_realtime(s);
    ASSERT_EQ(r.warnings.size(), 1u);
    EXPECT_NE(r.warnings[0].find("CPU 4096 does not exist"), std::string::npos);
  });
  t.join();
}

TEST(Realtime, EachSettingEitherTakesEffectOrSaysWhyNot) {
  RealtimeSettings s;
  s.cpu = 0;
  s.fifo_priority = 1;
  std::thread t([&] {  // a thread of its own: the test runner keeps its scheduling
    const auto r = apply_realtime(s);
    EXPECT_EQ(r.active.size() + r.warnings.size(), 2u);
    for (const auto& a : r.active) std::printf("active: %s\n", a.c_str());
    for (const auto& w : r.warnings) std::printf("warning: %s\n", w.c_str());
  });
  t.join();
}

}  // namespace
}  // namespace kiloservo::runtime
