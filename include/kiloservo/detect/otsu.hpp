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
#include <limits>

#include "kiloservo/core/image.hpp"

namespace kiloservo::detect {

using Histogram = std::array<std::uint32_t, 256>;

// Counts every `column_step`-th pixel of every `row_step`-th row (steps >= 1; 1 and 1 = every
// pixel). The sampled columns shift by one from one sampled row to the next, so that a column
// step does not alias with a pattern's columns. The cost is the counting (one read-modify-write
// of a table entry per pixel), not the reading: each step divides it.
void compute_histogram(ConstGrayView image, int row_step, int column_step, Histogram& out) noexcept;

struct OtsuResult {
  int threshold = 0;        // foreground is g > threshold
  double mean_below = 0.0;  // mean grey of {g <= t}
  double mean_above = 0.0;  // mean grey of {g > t} (equal to mean_below when that class is empty)
  std::uint64_t count_below = 0;
  std::uint64_t count_above = 0;
  double within_sd = 0.0;  // the two classes' pooled standard deviation about their own means
  // How far apart the class means are: in grey, and in within_sd. The separation is 2√3 ≈ 3.46
  // for a uniform range of levels (a smooth ramp), 2.65 for Gaussian noise at any σ; infinite
  // for two pure levels; 0 with a class empty.
  [[nodiscard]] double contrast() const noexcept { return mean_above - mean_below; }
  [[nodiscard]] double separation() const noexcept {
    const double apart = contrast();
    if (count_above == 0 || apart <= 0.0) return 0.0;
    return within_sd > 0.0 ? apart / within_sd : std::numeric_limits<double>::infinity();
  }
};

OtsuResult otsu_threshold(const Histogram& histogram) noexcept;

// A histogram's count, grey sum and sum of squares, and its occupied range (lowest and highest
// grey counted; -1 for none): what otsu_threshold() first computes, for a caller that has them.
struct HistogramMoments {
  std::uint64_t count = 0;
  std::uint64_t sum = 0;
  std::uint64_t squares = 0;
  int lowest = -1;
  int highest = -1;
  void add(int grey, std::uint32_t n) noexcept {
    count += n;
    sum += static_cast<std::uint64_t>(grey) * n;
    squares += static_cast<std::uint64_t>(grey * grey) * n;
    if (n != 0) {
      if (lowest < 0) lowest = grey;
      highest = grey;
    }
  }
};
HistogramMoments moments_of(const Histogram& histogram) noexcept;
OtsuResult otsu_threshold(const Histogram& histogram, const HistogramMoments& moments) noexcept;

}  // namespace kiloservo::detect
