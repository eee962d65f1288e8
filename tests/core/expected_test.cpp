// SPDX-License-Identifier: MIT
#include "kiloservo/core/expected.hpp"

#include <gtest/gtest.h>

namespace kiloservo {
namespace {

Expected<int> parse_positive(int v) {
  if (v <= 0) return Error("value " + std::to_string(v) + ": must be > 0");
  return v;
}

TEST(Expected, HoldsAValueOrAnError) {
  auto ok = parse_positive(3);
  ASSERT_TRUE(ok);
  EXPECT_EQ(*ok, 3);
  auto bad = parse_positive(-1);
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().what(), "value -1: must be > 0");
}

TEST(Expected, ErrorCollectsEveryViolationOnePerLine) {
  Error e;
  e.add("a: bad");
  Error f("b: worse");
  e.merge(f);
  EXPECT_EQ(e.messages().size(), 2U);
  EXPECT_EQ(e.what(), "a: bad\nb: worse");
  EXPECT_TRUE(to_expected(Error{}).has_value());
  EXPECT_FALSE(to_expected(e).has_value());
}

}  // namespace
}  // namespace kiloservo
