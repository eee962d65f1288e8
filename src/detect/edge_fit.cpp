// SPDX-License-Identifier: MIT
#include "kiloservo/detect/edge_fit.hpp"

#include <algorithm>
#include <cmath>

namespace kiloservo::detect {
namespace {

// Sums are taken relative to the first point (s and t of an edge are large coordinates with small
// spreads) in four interleaved accumulators: the sums do not wait on one another, and relative
// coordinates keep the one-pass normal equations as accurate as the two-pass form.
constexpr std::size_t kLanes = 4;

struct Sums {
  double n = 0.0, s = 0.0, ss = 0.0, t = 0.0, st = 0.0;
};

template <bool kAll>
Sums sums(std::span<const double> s, std::span<const double> t,
          std::span<const std::uint8_t> inlier, double s0, double t0) noexcept {
  double n[kLanes] = {}, ds[kLanes] = {}, dss[kLanes] = {}, dt[kLanes] = {}, dst[kLanes] = {};
  const std::size_t size = s.size();
  std::size_t i = 0;
  for (; i + kLanes <= size; i += kLanes) {
    for (std::size_t l = 0; l < kLanes; ++l) {
      const double w = kAll ? 1.0 : static_cast<double>(inlier[i + l]);
      const double a = s[i + l] - s0;
      const double b = t[i + l] - t0;
      n[l] += w;
      ds[l] += w * a;
      dss[l] += w * a * a;
      dt[l] += w * b;
      dst[l] += w * a * b;
    }
  }
  for (; i < size; ++i) {
    const double w = kAll ? 1.0 : static_cast<double>(inlier[i]);
    const double a = s[i] - s0;
    const double b = t[i] - t0;
    n[0] += w;
    ds[0] += w * a;
    dss[0] += w * a * a;
    dt[0] += w * b;
    dst[0] += w * a * b;
  }
  Sums out;
  for (std::size_t l = 0; l < kLanes; ++l) {
    out.n += n[l];
    out.s += ds[l];
    out.ss += dss[l];
    out.t += dt[l];
    out.st += dst[l];
  }
  return out;
}

bool least_squares(std::span<const double> s, std::span<const double> t,
                   std::span<const std::uint8_t> inlier, bool all, EdgeLine& line) noexcept {
  if (s.empty()) return false;
  const double s0 = s[0];
  const double t0 = t[0];
  const Sums sum = all ? sums<true>(s, t, inlier, s0, t0) : sums<false>(s, t, inlier, s0, t0);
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

}  // namespace

EdgeLine fit_edge_line(std::span<const double> s, std::span<const double> t,
                       std::span<std::uint8_t> inlier, std::span<double> scratch,
                       const EdgeFitOptions& options) noexcept {
  EdgeLine line;
  const std::size_t size = s.size();
  line.points = static_cast<int>(size);
  std::fill(inlier.begin(), inlier.end(), std::uint8_t{1});
  if (!least_squares(s, t, inlier, true, line)) return line;
  const double k = options.reject_sigmas * 1.4826;
  bool all = true;  // every point is an inlier
  for (int pass = 0; pass < 2; ++pass) {
    // Residuals of the current inliers (all of them on the first pass).
    std::size_t m = 0;
    double largest = 0.0;
    for (std::size_t i = 0; i < size; ++i) {
      const double r = std::abs(t[i] - line.at(s[i]));
      scratch[m] = r;
      m += all ? std::size_t{1} : std::size_t{inlier[i]};
      largest = std::max(largest, all || inlier[i] ? r : 0.0);
    }
    if (all) {
      // The gate max(k·median, tolerance) keeps every point when the largest residual is within
      // the tolerance, or when at most half the residuals r have k·r below the largest: then the
      // median (the sorted element m/2) has k·median >= largest. Counting is a pass, the median
      // a selection; the exact gate is needed only when a point is about to go.
      if (largest <= options.min_tolerance_px) break;
      std::size_t below = 0;
      for (std::size_t i = 0; i < m; ++i)
        below += k * scratch[i] < largest ? std::size_t{1} : std::size_t{0};
      if (below <= m / 2) break;
    }
    auto middle = scratch.begin() + static_cast<std::ptrdiff_t>(m / 2);
    std::nth_element(scratch.begin(), middle, scratch.begin() + static_cast<std::ptrdiff_t>(m));
    const double gate = std::max(k * *middle, options.min_tolerance_px);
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
  double sum_sq[kLanes] = {};
  std::size_t i = 0;
  for (; i + kLanes <= size; i += kLanes) {
    for (std::size_t l = 0; l < kLanes; ++l) {
      const double r = t[i + l] - line.at(s[i + l]);
      sum_sq[l] += (all || inlier[i + l]) ? r * r : 0.0;
    }
  }
  for (; i < size; ++i) {
    const double r = t[i] - line.at(s[i]);
    sum_sq[0] += (all || inlier[i]) ? r * r : 0.0;
  }
  const double total = (sum_sq[0] + sum_sq[1]) + (sum_sq[2] + sum_sq[3]);
  line.rms_px = line.inliers > 2 ? std::sqrt(total / (line.inliers - 2)) : 0.0;
  return line;
}

Vec2 intersect(const EdgeLine& h, const EdgeLine& v) noexcept {
  // y = h.c0 + h.c1 (x - h.s_ref),  x = v.c0 + v.c1 (y - v.s_ref)
  const double x = (v.c0 + v.c1 * (h.c0 - h.c1 * h.s_ref - v.s_ref)) / (1.0 - h.c1 * v.c1);
  return {x, h.at(x)};
}

}  // namespace kiloservo::detect
