// SPDX-License-Identifier: MIT
#include "kiloservo/detect/otsu.hpp"

#include <algorithm>
#include <cmath>

namespace kiloservo::detect {

void compute_histogram(ConstGrayView image, int row_step, int column_step,
                       Histogram& out) noexcept {
  // Four interleaved count tables break the store-to-load dependency of runs of equal pixels.
  std::array<std::array<std::uint32_t, 256>, 4> counts{};
  row_step = std::max(row_step, 1);
  const int step = std::max(column_step, 1);
  const int width = image.width();
  for (int y = 0, k = 0; y < image.height(); y += row_step, ++k) {
    const std::uint8_t* row = image.row(y);
    int x = k % step;  // the sampled columns shift by one from one sampled row to the next
    for (; x + 3 * step < width; x += 4 * step) {
      ++counts[0][row[x]];
      ++counts[1][row[x + step]];
      ++counts[2][row[x + 2 * step]];
      ++counts[3][row[x + 3 * step]];
    }
    for (; x < width; x += step) ++counts[0][row[x]];
  }
  for (std::size_t g = 0; g < 256; ++g) {
    out[g] = counts[0][g] + counts[1][g] + counts[2][g] + counts[3][g];
  }
}

HistogramMoments moments_of(const Histogram& histogram) noexcept {
  HistogramMoments m;
  for (std::size_t g = 0; g < 256; ++g) {
    m.add(static_cast<int>(g), histogram[g]);
  }
  return m;
}

OtsuResult otsu_threshold(const Histogram& histogram) noexcept {
  return otsu_threshold(histogram, moments_of(histogram));
}

OtsuResult otsu_threshold(const Histogram& histogram, const HistogramMoments& moments) noexcept {
  const std::uint64_t total = moments.count;
  const std::uint64_t total_sum = moments.sum;
  const std::uint64_t total_squares = moments.squares;
  const int lowest = moments.lowest;
  const int highest = moments.highest;
  OtsuResult result;
  if (total == 0) return result;
  // Between-class variance times total²: (n1·s0 - n0·s1)² / (n0·n1), in exact integers up to
  // the square (n0, s0: count and grey sum at or below t), compared as cross products (no
  // division). Only the occupied range can split: below it n0 = 0, from its top on n1 = 0.
  double best_num = -1.0;
  double best_den = 1.0;
  int best_t = lowest;
  std::uint64_t n0 = 0;
  std::uint64_t s0 = 0;
  std::uint64_t best_n0 = total;
  std::uint64_t best_s0 = total_sum;
  for (int t = lowest; t < highest; ++t) {
    // An empty bin leaves both classes, and so the variance, as they were: it cannot be a new
    // (strictly larger) maximum.
    if (histogram[static_cast<std::size_t>(t)] == 0) continue;
    n0 += histogram[static_cast<std::size_t>(t)];
    s0 += static_cast<std::uint64_t>(t) * histogram[static_cast<std::size_t>(t)];
    const std::uint64_t n1 = total - n0;
    const std::uint64_t s1 = total_sum - s0;
    const double d = static_cast<double>(static_cast<std::int64_t>(n1 * s0) -
                                         static_cast<std::int64_t>(n0 * s1));
    const double den = static_cast<double>(n0) * static_cast<double>(n1);
    if (d * d * best_den > best_num * den) {
      best_num = d * d;
      best_den = den;
      best_t = t;
      best_n0 = n0;
      best_s0 = s0;
    }
  }
  result.threshold = best_t;
  result.count_below = best_n0;
  result.count_above = total - best_n0;
  result.mean_below = static_cast<double>(best_s0) / static_cast<double>(best_n0);
  result.mean_above = result.count_above == 0 ? result.mean_below
                                              : static_cast<double>(total_sum - best_s0) /
                                                    static_cast<double>(result.count_above);
  // Pooled within-class variance: Σg² less each class's (Σg)²/n, over all the samples.
  const auto square_over = [](std::uint64_t sum, std::uint64_t n) {
    return n == 0 ? 0.0
                  : static_cast<double>(sum) * static_cast<double>(sum) / static_cast<double>(n);
  };
  const double within = static_cast<double>(total_squares) - square_over(best_s0, best_n0) -
                        square_over(total_sum - best_s0, result.count_above);
  result.within_sd = std::sqrt(std::max(within, 0.0) / static_cast<double>(total));
  return result;
}

}  // namespace kiloservo::detect
