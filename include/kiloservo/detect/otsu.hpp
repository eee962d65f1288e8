// SPDX-License-Identifier: MIT
// Otsu's threshold (Otsu 1979) on a 256-bin grey-level histogram.
//
// The threshold t splits the grey levels into {g <= t} and {g > t}; Otsu's t maximises the
// between-class variance w0·w1·(mu0 - mu1)². Ties go to the lowest t (as OpenCV), so the
// threshold of a bimodal image with an empty gap sits at the top of the lower mode. A histogram
// with a single occupied level gives that level (nothing lies above it).
//
// Real-time contract: both functions are noexcept, allocate nothing and take time linear in the
// pixels sampled (the histogram) or constant (the threshold).
#pragma once

#include <array>
#include <cstdint>

#include "kiloservo/core/image.hpp"

namespace kiloservo::detect {

using Histogram = std::array<std::uint32_t, 256>;

// Counts every pixel of every `row_step`-th row (row_step >= 1; 1 = every pixel). Rows, not a
// sparse grid, because whole rows are read at memory speed.
void compute_histogram(ConstGrayView image, int row_step, Histogram& out) noexcept;

struct OtsuResult {
  int threshold = 0;        // foreground is g > threshold
  double mean_below = 0.0;  // mean grey of {g <= t}
  double mean_above = 0.0;  // mean grey of {g > t} (equal to mean_below when that class is empty)
  std::uint64_t count_below = 0;
  std::uint64_t count_above = 0;
};

OtsuResult otsu_threshold(const Histogram& histogram) noexcept;

}  // namespace kiloservo::detect
