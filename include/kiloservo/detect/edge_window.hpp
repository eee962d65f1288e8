// SPDX-License-Identifier: MIT
// The edge pass's half window h for a feature's blur, and the pixel-locking tables of each.
//
// The area position of an edge (edge_pass.hpp) integrates a window [t - h, t + h] against level
// regions of 2 px just beyond its ends. Where the blur's tails reach those regions, the levels
// are part contrast and the window's response to a displaced edge falls below one: a pass then
// closes only part of the gap from its start line, and the neighbour test (a tenth of the
// contrast 2 px beyond the substrate region) takes the edge's own tail for a neighbour, so that
// a feature with wide gaps around it borrows its levels as in a dense pattern. With h = 2 that
// starts near σ 1.5 px. So a feature's window widens with its blur: h = the configuration's
// edge_window_px plus whole pixels up to about 2σ (round(2σ - h_min) more; at most
// max_edge_window_px), chosen after the first pass with the smallest window has measured σ.
// detect_accuracy, when this was introduced: "blur σ 1.5" RMS 0.0111 → 0.0101 px (largest error
// 0.051 → 0.044 px, 3σ 0.025 → 0.027 px: a wider window takes in more noise); squares with blur
// σ 2.5, 30 % vignetting and a 2° turn RMS 0.049 → 0.035 px, largest 0.152 → 0.100 px (3σ 0.059
// → 0.083 px). A feature whose blur is below 1.25 px keeps h = 2: the other scenes are unchanged
// (but for 1e-4 px in "contrast 20 grey"'s RMS x, whose noisy features measure more blur).
//
// Set-up: the constructor computes a PixelLocking for every window it may choose (the blur's
// ratio table for the smallest only: the blur is measured there); for_blur() is noexcept and
// allocation-free.
#pragma once

#include <cstddef>
#include <vector>

#include "kiloservo/detect/pixel_locking.hpp"

namespace kiloservo::detect {

class EdgeWindows {
 public:
  // `min_window_px`, `max_window_px`: the configuration's bounds (edge_window_px and
  // max_edge_window_px, validated by the caller).
  EdgeWindows(double min_window_px, double max_window_px);

  // The window for a blur σ (NaN: not measured, the smallest).
  [[nodiscard]] const PixelLocking& for_blur(double sigma_px) const noexcept;
  [[nodiscard]] const PixelLocking& smallest() const noexcept { return windows_.front(); }
  [[nodiscard]] std::size_t size() const noexcept { return windows_.size(); }

  // The rule alone: min + round(2σ - min) whole pixels, within [min, max] (NaN σ: min).
  static double window_for(double sigma_px, double min_window_px, double max_window_px) noexcept;

 private:
  std::vector<PixelLocking> windows_;  // min, min + 1, ... (at most max)
};

}  // namespace kiloservo::detect
