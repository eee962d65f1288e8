// SPDX-License-Identifier: MIT
#include "kiloservo/sim/live_stage.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <thread>

#include "../support/allocation_counter.hpp"

namespace kiloservo::sim {
namespace {

// 1 kg axes without friction: 1 N is 1 m/s².
StageConfig frictionless_stage() {
  StageConfig c;
  c.x = {1.0, 0.0, 0.0, 40.0};
  c.y = {1.0, 0.0, 0.0, 40.0};
  return c;
}

// The simulated drive applies a force from the time its command names (a drive latching at the
// loop's design delay), never before an earlier command, and a time already past means now.
TEST(LiveStage, AForceActsFromItsCommandTimeInOrder) {
  const StageConfig frictionless = frictionless_stage();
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

// A reader that comes late (a renderer stalled while the loop sent a period's command each
// millisecond, a brake among them) still has each command act from its own time: the brake from
// when it was sent, not from the last time the stage was read.
TEST(LiveStage, CommandsSentWhileNobodyReadsActAtTheirOwnTimes) {
  const StageConfig frictionless = frictionless_stage();
  LiveStage stage(frictionless);
  stage.reset(0.0);
  Vec2 x, v, a;
  stage.command({1.0, 0.0}, 0.0);
  stage.state(0.010, x, v, a);  // 1 m/s² for 10 ms: 10 mm/s
  ASSERT_NEAR(v.x, 10000.0, 1e-6);
  for (int k = 10; k <= 30; ++k) stage.command({k < 20 ? 0.0 : -1.0, 0.0}, 1e-3 * k);
  stage.state(0.025, x, v, a);  // coasting 10 .. 20 ms, braking 20 .. 25 ms
  EXPECT_NEAR(v.x, 10000.0 - 5000.0, 1e-6);
  EXPECT_NEAR(x.x, 50.0 + 100.0 + 50.0 - 12.5, 1e-6);  // µm
  EXPECT_EQ(stage.dropped_commands(), 0u);
}

// The loop's call allocates nothing, and a full ring (nobody reading for kCommands commands)
// drops the newest command and counts it rather than blocking.
TEST(LiveStage, CommandAllocatesNothingAndAFullRingDropsAndCounts) {
  LiveStage stage(StageConfig{});
  stage.reset(0.0);
  {
    testing::AllocationCounter counter;
    for (std::size_t k = 0; k < LiveStage::kCommands; ++k) {
      EXPECT_TRUE(stage.command({0.1, 0.0}, 1e-3 * static_cast<double>(k)));
    }
    EXPECT_EQ(counter.count(), 0u);
  }
  EXPECT_FALSE(stage.command({0.1, 0.0}, 10.0));
  EXPECT_EQ(stage.dropped_commands(), 1u);
  Vec2 x, v, a;
  stage.state(5.0, x, v, a);  // the reader empties the ring
  EXPECT_TRUE(stage.command({0.0, 0.0}, 5.0));
}

// A reader thread integrating while the loop thread commands: the same stage as when the commands
// are all read at the end (each acts at its time, whoever reads it).
TEST(LiveStage, AReaderThreadSeesTheCommandsAtTheirTimes) {
  const StageConfig frictionless = frictionless_stage();
  const auto force = [](int k) { return Vec2{0.5 * ((k / 7) % 3 - 1), 0.2 * ((k / 5) % 2)}; };
  constexpr int kSteps = 3000;
  LiveStage together(frictionless), alone(frictionless);
  together.reset(0.0);
  alone.reset(0.0);
  std::atomic<int> sent{0};
  std::thread reader([&] {
    Vec2 x, v, a;
    while (sent.load() < kSteps) together.state(1e-3 * sent.load(), x, v, a);
  });
  for (int k = 0; k < kSteps; ++k) {
    together.command(force(k), 1e-3 * k + 2e-4);
    alone.command(force(k), 1e-3 * k + 2e-4);
    sent.store(k + 1);
    if (k % 500 == 0) std::this_thread::yield();
  }
  reader.join();
  Vec2 x1, v1, a1, x2, v2, a2;
  together.state(3.5, x1, v1, a1);
  alone.state(3.5, x2, v2, a2);
  EXPECT_NEAR(x1.x, x2.x, 1e-6 * std::abs(x2.x) + 1e-9);
  EXPECT_NEAR(x1.y, x2.y, 1e-6 * std::abs(x2.y) + 1e-9);
  EXPECT_NEAR(v1.x, v2.x, 1e-6 * std::abs(v2.x) + 1e-9);
}

}  // namespace
}  // namespace kiloservo::sim
