// SPDX-License-Identifier: MIT
#include "kiloservo/sim/live_stage.hpp"

#include <gtest/gtest.h>

#include <limits>

namespace kiloservo::sim {
namespace {

// The simulated drive applies a force from the time its command names (a drive latching at the
// loop's design delay), never before an earlier command, and a time already past means now.
TEST(LiveStage, AForceActsFromItsCommandTimeInOrder) {
  StageConfig frictionless;
  frictionless.x = {1.0, 0.0, 0.0, 40.0};
  frictionless.y = {1.0, 0.0, 0.0, 40.0};
  LiveStage stage(frictionless);
  stage.reset(10.0);
  Vec2 x, v, a;
  stage.command({1.0, 0.0}, 10.001);  // 1 m/s² from 1 ms on
  stage.state(10.0005, x, v, a);
  EXPECT_EQ(x.x, 0.0);
  EXPECT_EQ(v.x, 0.0);
  stage.state(10.002, x, v, a);
  EXPECT_NEAR(v.x, 1000.0, 1e-6);      // µm/s
  EXPECT_NEAR(x.x, 0.5, 1e-9);         // µm
  stage.command({0.0, 0.0}, 10.0015);  // already past: from now (2 ms) on
  stage.state(10.003, x, v, a);
  EXPECT_NEAR(v.x, 1000.0, 1e-6);
  EXPECT_NEAR(x.x, 1.5, 1e-9);
  stage.command({0.0, 2.0}, 10.005);
  stage.command({0.0, -2.0}, 10.004);  // not before the one given first: from 5 ms on as well
  stage.state(10.006, x, v, a);
  EXPECT_NEAR(v.y, -2000.0, 1e-6);
  // A force for a while only (a brake to rest): x for 0.5 ms, then none, however long after.
  stage.command({-1.0, 2.0}, 10.007, {0.0005, std::numeric_limits<double>::infinity()});
  stage.state(10.010, x, v, a);
  EXPECT_NEAR(v.x, 1000.0 - 500.0, 1e-6);
  EXPECT_NEAR(v.y, -2000.0 + 2000.0 * 2.0, 1e-6);  // -2 m/s² until 7 ms, then +2 m/s²
}

}  // namespace
}  // namespace kiloservo::sim
