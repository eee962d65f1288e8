// SPDX-License-Identifier: MIT
#include "kiloservo/detect/edge_window.hpp"

#include <algorithm>
#include <cmath>

namespace kiloservo::detect {

double EdgeWindows::window_for(double sigma_px, double min_window_px,
                               double max_window_px) noexcept {
  if (!(sigma_px > 0.0)) return min_window_px;  // NaN too
  const double more = std::round(2.0 * std::min(sigma_px, 1e3) - min_window_px);
  const double steps = std::floor(std::max(max_window_px - min_window_px, 0.0));
  return min_window_px + std::clamp(more, 0.0, steps);
}

EdgeWindows::EdgeWindows(double min_window_px, double max_window_px) {
  const int steps = static_cast<int>(std::floor(std::max(max_window_px - min_window_px, 0.0)));
  windows_.reserve(static_cast<std::size_t>(steps) + 1);
  for (int k = 0; k <= steps; ++k) windows_.emplace_back(min_window_px + k, /*blur_table=*/k == 0);
}

const PixelLocking& EdgeWindows::for_blur(double sigma_px) const noexcept {
  const double h = window_for(sigma_px, smallest().window_px(), windows_.back().window_px());
  const auto k = static_cast<std::size_t>(std::lround(h - smallest().window_px()));
  return windows_[std::min(k, windows_.size() - 1)];
}

}  // namespace kiloservo::detect
