// SPDX-License-Identifier: MIT
#include "kiloservo/detect/edge_window.hpp"

#include <algorithm>
#include <cmath>

namespace kiloservo::detect {

namespace {

// Whole pixels from the smallest window to the largest, that within PixelLocking's bound: 0 for
// bounds that are NaN or the wrong way round.
int whole_steps(double min_window_px, double max_window_px) noexcept {
  const double span = std::min(max_window_px, PixelLocking::kMaxWindowPx) - min_window_px;
  return span >= 1.0 ? static_cast<int>(std::floor(span)) : 0;
}

}  // namespace

double EdgeWindows::window_for(double sigma_px, double min_window_px,
                               double max_window_px) noexcept {
  if (!(sigma_px > 0.0)) return min_window_px;  // NaN too
  const double more = std::round(2.0 * std::min(sigma_px, 1e3) - min_window_px);
  return min_window_px + std::clamp(more, 0.0, 1.0 * whole_steps(min_window_px, max_window_px));
}

EdgeWindows::EdgeWindows(double min_window_px, double max_window_px) {
  const int steps = whole_steps(min_window_px, max_window_px);
  windows_.reserve(static_cast<std::size_t>(steps) + 1);
  for (int k = 0; k <= steps; ++k) windows_.emplace_back(min_window_px + k);
}

const PixelLocking& EdgeWindows::for_blur(double sigma_px) const noexcept {
  const double h = window_for(sigma_px, smallest().window_px(), windows_.back().window_px());
  const auto k = static_cast<std::size_t>(std::lround(h - smallest().window_px()));
  return windows_[std::min(k, windows_.size() - 1)];
}

}  // namespace kiloservo::detect
