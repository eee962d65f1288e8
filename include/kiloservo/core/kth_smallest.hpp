// SPDX-License-Identifier: MIT
// kth_smallest(): the value std::nth_element() would put at position k, found by counting.
//
// A robust line fit needs the median of its residuals on every edge that has an outlier (dust,
// a defect): some ten a frame. std::nth_element() partitions with a branch per element, and on
// the ~45 residuals of an edge it mispredicts about every other one (~500 ns each, measured).
// Here the bracket (lo, hi] that holds the value is halved instead: a pass counts the values at
// or below its middle, without a branch, until at most kFew values lie inside; those few are
// gathered and sorted. About 4 passes on clean noise, 8 with a far outlier stretching the range:
// ~140 ns on the same residuals. The result is exactly the k-th smallest, ties included.
//
// A bracket that halving cannot narrow (many equal values, an infinite one) goes to
// std::nth_element() after all, as do more than kMaxPasses passes: bounded either way.
//
// Real-time contract: noexcept, no allocation. The values must not be NaN; they are reordered
// only on the std::nth_element() path.
#pragma once

#include <algorithm>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <span>

namespace kiloservo {

namespace detail {

template <std::floating_point T>
std::size_t count_at_or_below(std::span<const T> values, T x) noexcept {
  std::uint32_t count = 0;  // 32 bits: the comparisons vectorise
  for (const T v : values) count += static_cast<std::uint32_t>(v <= x);
  return count;
}

}  // namespace detail

template <std::floating_point T>
T kth_smallest(std::span<T> values, std::size_t k) noexcept {
  constexpr std::size_t kFew = 8;
  constexpr int kMaxPasses = 48;
  const std::size_t n = values.size();
  if (k >= n) return T{};
  const std::span<const T> v{values};
  T lo = v[0], hi = v[0];
  for (const T x : v) {
    lo = std::min(lo, x);
    hi = std::max(hi, x);
  }
  // Invariant: below_lo = #(v <= lo) <= k < #(v <= hi) = upto_hi; the k-th is in (lo, hi].
  std::size_t below_lo = detail::count_at_or_below(v, lo);
  if (below_lo > k) return lo;
  std::size_t upto_hi = n;
  const auto selected = [&] {
    std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
    return values[k];
  };
  for (int pass = 0; upto_hi - below_lo > kFew; ++pass) {
    const T mid = lo + (hi - lo) / 2;
    if (pass == kMaxPasses || !(mid > lo && mid < hi)) return selected();
    const std::size_t c = detail::count_at_or_below(v, mid);
    if (c > k) {
      hi = mid;
      upto_hi = c;
    } else {
      lo = mid;
      below_lo = c;
    }
  }
  // The few in (lo, hi], gathered without a branch (the slot after the last is overwritten
  // freely), then sorted by insertion.
  T few[kFew + 1];
  std::fill_n(few, kFew + 1, hi);
  std::size_t m = 0;
  for (const T x : v) {
    few[m] = x;
    m += static_cast<std::size_t>((x > lo) & (x <= hi));
  }
  for (std::size_t i = 1; i < m; ++i) {
    const T x = few[i];
    std::size_t j = i;
    for (; j > 0 && few[j - 1] > x; --j) few[j] = few[j - 1];
    few[j] = x;
  }
  return few[k - below_lo];
}

}  // namespace kiloservo
