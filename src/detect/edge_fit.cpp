// SPDX-License-Identifier: MIT
#include "kiloservo/detect/edge_fit.hpp"

#include <algorithm>
#include <cmath>

#include "kiloservo/core/kth_smallest.hpp"
#include "kiloservo/core/robust_gate.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace kiloservo::detect {
namespace {

// Sums are taken relative to the first point (s and t of an edge are large coordinates with small
// spreads), so the one-pass normal equations are as accurate as the two-pass form. Two-lane
// vectors (GCC/Clang vector extensions: SSE2 on x86-64, NEON on AArch64, scalar elsewhere) and
// independent accumulators keep the sums from waiting on one another.
using V2 = double __attribute__((vector_size(16)));

inline V2 load2(const double* p) noexcept {
  V2 v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}
inline double lanes(V2 v) noexcept { return v[0] + v[1]; }
// |v| and max(a, b) lane by lane, without the compare-and-blend of a vector ternary.
using I2 = std::int64_t __attribute__((vector_size(16)));
inline V2 abs2(V2 v) noexcept {
  constexpr std::int64_t kMagnitude = 0x7fffffffffffffff;
  return reinterpret_cast<V2>(reinterpret_cast<I2>(v) & I2{kMagnitude, kMagnitude});
}
inline V2 max2(V2 a, V2 b) noexcept {
#if defined(__SSE2__)
  return _mm_max_pd(a, b);
#else
  return V2{std::max(a[0], b[0]), std::max(a[1], b[1])};
#endif
}

// How many of the m values a have k·a < largest.
std::size_t count_below(const double* a, std::size_t m, double k, double largest) noexcept {
  const V2 k2 = {k, k};
  const V2 l2 = {largest, largest};
  I2 count2 = {};
  std::size_t j = 0;
  for (; j + 2 <= m; j += 2) count2 -= reinterpret_cast<I2>(k2 * load2(a + j) < l2);
  std::size_t below = static_cast<std::size_t>(count2[0] + count2[1]);
  for (; j < m; ++j) below += k * a[j] < largest ? std::size_t{1} : std::size_t{0};
  return below;
}

using Sums = LineSums;

Sums sums_all(std::span<const double> s, std::span<const double> t, double s0, double t0) noexcept {
  const std::size_t size = s.size();
  const V2 vs0 = {s0, s0};
  const V2 vt0 = {t0, t0};
  V2 ds = {}, dss = {}, dt = {}, dst = {};
  std::size_t i = 0;
  for (; i + 2 <= size; i += 2) {
    const V2 a = load2(&s[i]) - vs0;
    const V2 b = load2(&t[i]) - vt0;
    ds += a;
    dss += a * a;
    dt += b;
    dst += a * b;
  }
  Sums out{static_cast<double>(size), lanes(ds), lanes(dss), lanes(dt), lanes(dst)};
  for (; i < size; ++i) {
    const double a = s[i] - s0;
    const double b = t[i] - t0;
    out.s += a;
    out.ss += a * a;
    out.t += b;
    out.st += a * b;
  }
  return out;
}

Sums sums_inliers(std::span<const double> s, std::span<const double> t,
                  std::span<const std::uint8_t> inlier, double s0, double t0) noexcept {
  Sums out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const double w = inlier[i];
    const double a = s[i] - s0;
    const double b = t[i] - t0;
    out.n += w;
    out.s += w * a;
    out.ss += w * a * a;
    out.t += w * b;
    out.st += w * a * b;
  }
  return out;
}

bool solve(const Sums& sum, double s0, double t0, EdgeLine& line) noexcept {
  if (sum.n < 2.0) return false;
  const double mean_s = sum.s / sum.n;
  const double mean_t = sum.t / sum.n;
  const double sss = sum.ss - sum.s * mean_s;
  const double sst = sum.st - sum.s * mean_t;
  line.s_ref = s0 + mean_s;
  line.c0 = t0 + mean_t;
  line.c1 = sss > 0.0 ? sst / sss : 0.0;
  line.inliers = static_cast<int>(sum.n);
  return true;
}

bool least_squares(std::span<const double> s, std::span<const double> t,
                   std::span<const std::uint8_t> inlier, bool all, EdgeLine& line) noexcept {
  if (s.empty()) return false;
  const double s0 = s[0];
  const double t0 = t[0];
  return solve(all ? sums_all(s, t, s0, t0) : sums_inliers(s, t, inlier, s0, t0), s0, t0, line);
}

}  // namespace

EdgeLine fit_edge_line(std::span<const double> s, std::span<const double> t,
                       std::span<std::uint8_t> inlier, std::span<double> scratch,
                       const EdgeFitOptions& options, const LineSums* all_sums) noexcept {
  EdgeLine line;
  const std::size_t size = s.size();
  line.points = static_cast<int>(size);
  std::fill(inlier.begin(), inlier.end(), std::uint8_t{1});
  if (all_sums != nullptr) {
    if (size == 0 || !solve(*all_sums, all_sums->s0, all_sums->t0, line)) return line;
  } else if (!least_squares(s, t, inlier, true, line)) {
    return line;
  }
  const double k = options.reject_sigmas * kSigmaPerMedianAbs;
  bool all = true;          // every point is an inlier
  double all_sum_sq = 0.0;  // the residuals' squares while every point is an inlier
  for (int pass = 0; pass < 2; ++pass) {
    std::size_t m = 0;
    if (all) {
      // The residuals, their largest and their squares in one pass.
      const V2 c0 = {line.c0, line.c0};
      const V2 c1 = {line.c1, line.c1};
      const V2 ref = {line.s_ref, line.s_ref};
      V2 largest2 = {};
      V2 sq2 = {};
      std::size_t i = 0;
      for (; i + 2 <= size; i += 2) {
        const V2 r = load2(&t[i]) - (c0 + c1 * (load2(&s[i]) - ref));
        const V2 a = abs2(r);
        __builtin_memcpy(&scratch[i], &a, sizeof a);
        largest2 = max2(a, largest2);
        sq2 += r * r;
      }
      double largest = std::max(largest2[0], largest2[1]);
      all_sum_sq = lanes(sq2);
      for (; i < size; ++i) {
        const double r = t[i] - line.at(s[i]);
        scratch[i] = std::abs(r);
        largest = std::max(largest, scratch[i]);
        all_sum_sq += r * r;
      }
      m = size;
      // The gate max(k·median, tolerance) keeps every point when the largest residual is within
      // the tolerance, or when at most half the residuals r have k·r below the largest: then the
      // median (the sorted element m/2) has k·median >= largest. Counting is a pass, the median
      // a selection; the exact gate is needed only when a point is about to go.
      if (largest <= options.min_tolerance_px) break;
      const std::size_t below = count_below(scratch.data(), m, k, largest);
      if (below <= m / 2) break;
    } else {
      for (std::size_t i = 0; i < size; ++i) {
        scratch[m] = std::abs(t[i] - line.at(s[i]));
        m += inlier[i];
      }
    }
    const double median = kth_smallest(scratch.first(m), m / 2);
    const double gate = robust_gate(median, options.reject_sigmas, options.min_tolerance_px);
    bool changed = false;
    for (std::size_t i = 0; i < size; ++i) {
      const std::uint8_t keep = std::abs(t[i] - line.at(s[i])) <= gate ? 1 : 0;
      changed = changed || keep != inlier[i];
      inlier[i] = keep;
    }
    if (!changed) break;
    all = false;
    if (!least_squares(s, t, inlier, false, line)) return line;
  }
  if (all) {
    line.rms_px = line.inliers > 2 ? std::sqrt(all_sum_sq / (line.inliers - 2)) : 0.0;
    return line;
  }
  double total = 0.0;
  for (std::size_t i = 0; i < size; ++i) {
    const double r = t[i] - line.at(s[i]);
    total += inlier[i] ? r * r : 0.0;
  }
  line.rms_px = line.inliers > 2 ? std::sqrt(total / (line.inliers - 2)) : 0.0;
  return line;
}

}  // namespace kiloservo::detect
