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
// max_edge_window_px). The first pass over a feature, with the smallest window, measures σ; where
// that asks for a wider window, the passes run again with it, the neighbours beyond the edges
// and σ measured anew (the level regions moved out, and the blur's profile reaches farther:
// with the smallest window's ±3 px the ratio hardly changes beyond σ 2 px), and once more where
// that σ asks for yet another window (run_with_blur_window()).
// detect_accuracy, when this was introduced: "blur σ 1.5" RMS 0.0111 → 0.0101 px (largest error
// 0.051 → 0.044 px, 3σ 0.025 → 0.027 px: a wider window takes in more noise); squares with blur
// σ 2.5, 30 % vignetting and a 2° turn RMS 0.049 → 0.033 px, largest 0.152 → 0.120 px (3σ 0.059
// → 0.075 px). A feature whose blur is below 1.25 px keeps h = 2: the other scenes are unchanged.
//
// Set-up: the constructor computes a PixelLocking for every window it may choose; for_blur() is
// noexcept and allocation-free.
#pragma once

#include <cmath>
#include <cstddef>
#include <limits>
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

// A feature's passes with the window of its blur `blur_px` (NaN: the smallest, and the pass
// measures it): `run(window)` runs them, measuring σ into `blur_px` while it is NaN; where σ then
// asks for another window, again with that one — σ measured anew the first time the window
// widens from an unmeasured blur — and once more where that σ asks for yet another. The caller
// measures the neighbours anew whenever the window changes. False where a run fails.
template <class Run>
bool run_with_blur_window(const EdgeWindows& windows, double& blur_px, Run&& run) noexcept {
  const PixelLocking* window = &windows.for_blur(blur_px);
  const bool measured = !std::isnan(blur_px);
  if (!run(*window)) return false;
  for (int round = 0; round < 2; ++round) {
    const PixelLocking* next = &windows.for_blur(blur_px);
    if (next == window) return true;
    if (round == 0 && !measured && next->window_px() > window->window_px()) {
      blur_px = std::numeric_limits<double>::quiet_NaN();
    }
    window = next;
    if (!run(*window)) return false;
  }
  return true;
}

}  // namespace kiloservo::detect
