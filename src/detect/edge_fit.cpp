// SPDX-License-Identifier: MIT
#include "kiloservo/detect/edge_fit.hpp"

#include <algorithm>
#include <cmath>

namespace kiloservo::detect {
namespace {

bool least_squares(std::span<const double> s, std::span<const double> t,
                   std::span<const std::uint8_t> inlier, EdgeLine& line) noexcept {
  double n = 0.0;
  double sum_s = 0.0;
  double sum_t = 0.0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (!inlier[i]) continue;
    n += 1.0;
    sum_s += s[i];
    sum_t += t[i];
  }
  if (n < 2.0) return false;
  const double mean_s = sum_s / n;
  const double mean_t = sum_t / n;
  double sss = 0.0;
  double sst = 0.0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (!inlier[i]) continue;
    sss += (s[i] - mean_s) * (s[i] - mean_s);
    sst += (s[i] - mean_s) * (t[i] - mean_t);
  }
  line.s_ref = mean_s;
  line.c0 = mean_t;
  line.c1 = sss > 0.0 ? sst / sss : 0.0;
  line.inliers = static_cast<int>(n);
  return true;
}

}  // namespace

EdgeLine fit_edge_line(std::span<const double> s, std::span<const double> t,
                       std::span<std::uint8_t> inlier, std::span<double> scratch,
                       const EdgeFitOptions& options) noexcept {
  EdgeLine line;
  line.points = static_cast<int>(s.size());
  std::fill(inlier.begin(), inlier.end(), std::uint8_t{1});
  if (!least_squares(s, t, inlier, line)) return line;
  for (int pass = 0; pass < 2; ++pass) {
    std::size_t m = 0;
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (inlier[i]) scratch[m++] = std::abs(t[i] - line.at(s[i]));
    }
    auto middle = scratch.begin() + static_cast<std::ptrdiff_t>(m / 2);
    std::nth_element(scratch.begin(), middle, scratch.begin() + static_cast<std::ptrdiff_t>(m));
    const double gate =
        std::max(options.reject_sigmas * 1.4826 * *middle, options.min_tolerance_px);
    bool changed = false;
    for (std::size_t i = 0; i < s.size(); ++i) {
      const std::uint8_t keep = std::abs(t[i] - line.at(s[i])) <= gate ? 1 : 0;
      changed = changed || keep != inlier[i];
      inlier[i] = keep;
    }
    if (!changed) break;
    if (!least_squares(s, t, inlier, line)) return line;
  }
  double sum_sq = 0.0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (inlier[i]) sum_sq += (t[i] - line.at(s[i])) * (t[i] - line.at(s[i]));
  }
  line.rms_px = line.inliers > 2 ? std::sqrt(sum_sq / (line.inliers - 2)) : 0.0;
  return line;
}

Vec2 intersect(const EdgeLine& h, const EdgeLine& v) noexcept {
  // y = h.c0 + h.c1 (x - h.s_ref),  x = v.c0 + v.c1 (y - v.s_ref)
  const double x = (v.c0 + v.c1 * (h.c0 - h.c1 * h.s_ref - v.s_ref)) / (1.0 - h.c1 * v.c1);
  return {x, h.at(x)};
}

}  // namespace kiloservo::detect
