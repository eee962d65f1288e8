// SPDX-License-Identifier: MIT
#include "kiloservo/io/config_schema.hpp"

#include <gtest/gtest.h>

namespace kiloservo::io {
namespace {

struct Fields {
  double gain = 1.5;
  int count = 3;
  std::uint64_t seed = 9;
  bool on = false;
  std::string mode = "fast";
  std::optional<double> centre;
};

ConfigSchema schema_for(Fields& f) {
  ConfigSchema s;
  s.add("a.gain", &f.gain, Bounds{0, 10, true}, "gain");
  s.add("a.count", &f.count, Bounds{1, 100}, "count");
  s.add("a.seed", &f.seed, "seed");
  s.add("b.on", &f.on, "switch");
  s.add("b.mode", &f.mode, {"fast", "slow"}, "mode");
  s.add("b.centre", &f.centre, Bounds{-5, 5}, "optional");
  return s;
}

TEST(ConfigSchema, OverridesOnlyTheKeysItNames) {
  Fields f;
  auto s = schema_for(f);
  ASSERT_TRUE(s.apply("[a]\ncount = 7\n[b]\nmode = \"slow\"\ncentre = 2\n", "t.toml"));
  EXPECT_EQ(f.count, 7);
  EXPECT_EQ(f.mode, "slow");
  EXPECT_EQ(f.centre, 2.0);
  EXPECT_EQ(f.gain, 1.5);
  EXPECT_EQ(f.seed, 9U);
  EXPECT_FALSE(f.on);
}

TEST(ConfigSchema, AcceptsDottedKeysAndIntegersForFloats) {
  Fields f;
  auto s = schema_for(f);
  ASSERT_TRUE(s.apply("a.gain = 2\nb.on = true\n", "t.toml"));
  EXPECT_EQ(f.gain, 2.0);
  EXPECT_TRUE(f.on);
}

TEST(ConfigSchema, ReportsEveryViolationWithKeyValueAndRule) {
  Fields f;
  auto s = schema_for(f);
  auto r = s.apply(
      "[a]\ngain = 0.0\ncount = 2.5\nseed = -1\ngian = 3\n[b]\non = 1\nmode = \"medium\"\ncentre = "
      "7\n[c]\nx = 1\n",
      "t.toml");
  ASSERT_FALSE(r);
  const auto& m = r.error().messages();
  ASSERT_EQ(m.size(), 8U) << r.error().what();
  EXPECT_EQ(m[0], "t.toml:2: a.gain = 0.0: must be in (0, 10]");
  EXPECT_EQ(m[1], "t.toml:3: a.count = 2.5: must be an integer");
  EXPECT_EQ(m[2], "t.toml:4: a.seed = -1: must be >= 0");
  EXPECT_EQ(m[3], "t.toml:5: unknown key 'a.gian' (did you mean 'a.gain'?)");
  EXPECT_EQ(m[4], "t.toml:7: b.on = 1: must be true or false");
  EXPECT_EQ(m[5], "t.toml:8: b.mode = \"medium\": must be one of \"fast\", \"slow\"");
  EXPECT_EQ(m[6], "t.toml:9: b.centre = 7: must be in [-5, 5]");
  EXPECT_EQ(m[7], "t.toml:10: unknown key 'c'");
}

TEST(ConfigSchema, ChangesNothingWhenAnyKeyIsBad) {
  Fields f;
  auto s = schema_for(f);
  ASSERT_FALSE(s.apply("[a]\ncount = 50\ngain = -1\n", "t.toml"));
  EXPECT_EQ(f.count, 3);
}

TEST(ConfigSchema, NonFiniteNumbersAreRejected) {
  Fields f;
  auto s = schema_for(f);
  auto r = s.apply("a.gain = nan\n", "t.toml");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().what(), "t.toml:1: a.gain = nan: must be in (0, 10]");
}

TEST(ConfigSchema, MalformedLinesNameTheLineAndTheShape) {
  Fields f;
  auto s = schema_for(f);
  auto r = s.apply(
      "[a]\ngain = = 3\ncount = [1, 2]\n[*[\nb.mode = \"s\u00a0low\"\n# µm in a comment is fine\n",
      "t.toml");
  ASSERT_FALSE(r);
  const auto& m = r.error().messages();
  ASSERT_EQ(m.size(), 4U) << r.error().what();
  EXPECT_EQ(m[0], "t.toml:2: gain = = 3: must be a number, true, false or a one-line string");
  EXPECT_EQ(m[1], "t.toml:3: count = [1, 2]: must be a number, true, false or a one-line string");
  EXPECT_EQ(m[2], "t.toml:4: expected 'key = value', '[table]' or a comment");
  EXPECT_EQ(
      m[3],
      "t.toml:5: a control or non-ASCII character outside a comment: the file must be ASCII text");
}

TEST(ConfigSchema, InvalidTomlNamesTheLine) {
  Fields f;
  auto s = schema_for(f);
  auto r = s.apply("[a]\ngain = 1\ngain = 2\n", "t.toml");  // a duplicate key: flat, but not TOML
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().what().rfind("t.toml:3: not valid TOML", 0), 0U) << r.error().what();
}

TEST(ConfigSchema, WrittenFileReadsBackToTheSameValues) {
  Fields f;
  f.gain = 0.1;
  f.mode = "slow";
  f.centre = -1.25;
  auto s = schema_for(f);
  const std::string text = s.to_toml();
  Fields g;
  auto t = schema_for(g);
  ASSERT_TRUE(t.apply(text, "dump")) << text;
  EXPECT_EQ(g.gain, 0.1);
  EXPECT_EQ(g.mode, "slow");
  EXPECT_EQ(g.centre, -1.25);
}

}  // namespace
}  // namespace kiloservo::io
