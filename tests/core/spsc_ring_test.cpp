// SPDX-License-Identifier: MIT
#include "kiloservo/core/spsc_ring.hpp"

#include <gtest/gtest.h>

#include <thread>

#include "../support/allocation_counter.hpp"

namespace kiloservo {
namespace {

TEST(SpscRing, RefusesAPushWhenFullAndKeepsOrder) {
  SpscRing<int> ring(4);
  EXPECT_EQ(ring.capacity(), 4u);
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(ring.push(i));
  EXPECT_FALSE(ring.push(99));
  int v = -1;
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(ring.pop(v));
    EXPECT_EQ(v, i);
  }
  EXPECT_FALSE(ring.pop(v));
}

TEST(SpscRing, PassesEveryValueInOrderBetweenTwoThreads) {
  SpscRing<std::uint64_t> ring(64);
  constexpr std::uint64_t kN = 50000;
  std::uint64_t refused = 0;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kN;) {
      if (ring.push(i)) {
        ++i;
      } else {
        ++refused;
        std::this_thread::yield();
      }
    }
  });
  std::uint64_t expected = 0, v = 0;
  while (expected < kN) {
    if (ring.pop(v)) {
      ASSERT_EQ(v, expected);
      ++expected;
    } else {
      std::this_thread::yield();
    }
  }
  producer.join();
  std::printf("ring of 64: %llu pushes refused while full\n",
              static_cast<unsigned long long>(refused));
}

TEST(SpscRing, PushAndPopAllocateNothing) {
  SpscRing<double> ring(8);
  testing::AllocationCounter counter;
  double v = 0;
  for (int i = 0; i < 100; ++i) {
    ring.push(i);
    ring.pop(v);
  }
  EXPECT_EQ(counter.count(), 0u);
}

}  // namespace
}  // namespace kiloservo
