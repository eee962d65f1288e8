// SPDX-License-Identifier: MIT
// The hypervisor's share of the CPU time, from /proc/stat's text.
#include "kiloservo/runtime/host_steal.hpp"

#include <gtest/gtest.h>

namespace kiloservo::runtime {
namespace {

constexpr std::string_view kStat =
    "cpu  100 5 50 800 10 2 3 30 7 0\n"
    "cpu0 60 5 20 400 5 1 2 20 7 0\n"
    "cpu1 40 0 30 400 5 1 1 10 0 0\n"
    "intr 12345 0 0\n";

TEST(HostSteal, TheCpuLineGivesStealAndTheTotalOfItsFirstEightValues) {
  const auto t = parse_cpu_times(kStat);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->steal, 30u);
  EXPECT_EQ(t->total, 100u + 5 + 50 + 800 + 10 + 2 + 3 + 30);  // guest is within user already
  // A kernel's line with exactly eight values, after another line; tabs as blanks.
  const auto u = parse_cpu_times("btime 1\ncpu\t1 2 3 4 5 6 7 8\n");
  ASSERT_TRUE(u);
  EXPECT_EQ(u->steal, 8u);
  EXPECT_EQ(u->total, 36u);
}

TEST(HostSteal, AMalformedOrMissingLineIsUnknown) {
  for (const char* text :
       {"", "cpu0 1 2 3 4 5 6 7 8\n", "cpu  1 2 3 4 5 6 7\n", "cpu  1 2 3 4 5 6 7 x\n",
        "cpu  1 2 3 -4 5 6 7 8\n", "cpu  1 2 3 4 5 6 7 8x\n", "cpux 1 2 3 4 5 6 7 8\n",
        "cpu  99999999999999999999 2 3 4 5 6 7 8\n", "cpu  18446744073709551615 1 0 0 0 0 0 0\n"}) {
    EXPECT_FALSE(parse_cpu_times(text)) << text;
  }
}

TEST(HostSteal, TheShareIsOfTheTimeBetweenTwoReadings) {
  const auto a = parse_cpu_times("cpu  100 0 0 800 0 0 0 100\n");
  const auto b = parse_cpu_times("cpu  200 0 0 1600 0 0 0 200\n");
  const auto pct = steal_pct(a, b);
  ASSERT_TRUE(pct);
  EXPECT_DOUBLE_EQ(*pct, 10.0);              // 100 of 1000 ticks
  EXPECT_FALSE(steal_pct(a, a));             // no time passed
  EXPECT_FALSE(steal_pct(b, a));             // backwards
  EXPECT_FALSE(steal_pct(std::nullopt, b));  // unknown
}

TEST(HostSteal, ThisMachineHasAReadingWhereItHasProcStat) {
  const auto now = read_cpu_times();
  if (!now) GTEST_SKIP() << "no /proc/stat here";
  EXPECT_GT(now->total, 0u);
  EXPECT_LE(now->steal, now->total);
}

}  // namespace
}  // namespace kiloservo::runtime
