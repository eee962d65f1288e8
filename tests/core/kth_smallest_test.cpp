// SPDX-License-Identifier: MIT
#include "kiloservo/core/kth_smallest.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "kiloservo/core/random.hpp"

namespace kiloservo {
namespace {

// Every k of `values`, against the sorted copy.
template <class T>
void expect_every_k(const std::vector<T>& values, const char* what) {
  std::vector<T> sorted = values;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t k = 0; k < values.size(); ++k) {
    std::vector<T> work = values;
    const T got = kth_smallest(std::span<T>{work}, k);
    ASSERT_EQ(got, sorted[k]) << what << ", n " << values.size() << ", k " << k;
    std::sort(work.begin(), work.end());
    ASSERT_EQ(work, sorted) << what << ": the values are only reordered";
  }
}

TEST(KthSmallest, IsTheSortedElementForNoiseOutliersAndTies) {
  Xoshiro256pp rng(17);
  const NormalSampler normal;
  for (std::size_t n : {1u, 2u, 3u, 8u, 9u, 17u, 43u, 64u, 130u}) {
    std::vector<float> residuals(n), outliers(n), ties(n), clustered(n);
    std::vector<double> wide(n);
    for (std::size_t i = 0; i < n; ++i) {
      residuals[i] = static_cast<float>(std::abs(0.03 * normal(rng)));
      // Dust on an edge: a run of points far off the line.
      outliers[i] = i >= n / 3 && i < n / 3 + 3 ? 2.0F + static_cast<float>(i) : residuals[i];
      ties[i] = static_cast<float>(static_cast<int>(std::abs(3.0 * normal(rng))));
      clustered[i] = 1.0F + static_cast<float>(i % 3) * std::numeric_limits<float>::epsilon();
      wide[i] = std::exp(20.0 * normal(rng));  // magnitudes from 1e-30 to 1e30
    }
    expect_every_k(residuals, "residuals");
    expect_every_k(outliers, "outliers");
    expect_every_k(ties, "small integers");
    expect_every_k(clustered, "adjacent floats");
    expect_every_k(wide, "60 decades");
  }
}

TEST(KthSmallest, HandlesSignsInfinitiesAndEqualValues) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  expect_every_k(std::vector<double>{-3.0, 2.0, -inf, 0.0, inf, 1e-300, -0.5, 7.0, 7.0, 7.0, 1.0},
                 "signs and infinities");
  expect_every_k(std::vector<double>(20, 0.25), "all equal");
  std::vector<float> mostly_equal(50, 1.0F);
  mostly_equal[7] = 0.0F;
  mostly_equal[31] = 3.0F;
  expect_every_k(mostly_equal, "mostly equal");
}

TEST(KthSmallest, AnIndexOutOfRangeGivesZero) {
  std::vector<float> none;
  EXPECT_EQ(kth_smallest(std::span<float>{none}, 0), 0.0F);
  std::vector<float> two{1.0F, 2.0F};
  EXPECT_EQ(kth_smallest(std::span<float>{two}, 2), 0.0F);
}

}  // namespace
}  // namespace kiloservo
