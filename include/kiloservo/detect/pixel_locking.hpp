// SPDX-License-Identifier: MIT
// The pixel locking of the area edge position, the blur that sets it, and the window's response
// to shading across an edge.
//
// The edge pass (src/detect/edge_pass.hpp) integrates a window [t - h, t + h] across an edge,
// and level regions of 2 px beyond its ends, with the pixels that those ends cut taken as
// uniform. The part of an end pixel inside the window is the one nearer the edge, and the end
// pixels on the two sides lie at distances from the edge that differ with its sub-pixel phase,
// so their errors cancel only at phases 0 and ½. For a straight edge blurred by a Gaussian of σ
// px, integrated over unit pixels, with the window centred on it and 2h a whole number of pixels,
// the position then errs by
//   E = K(σ)·g(w),   g(w) = (w - ½)·w·(1 - w),
// w the weight of the window's first pixel (its part inside the window, in (0, 1]), on either side
// of a feature and for either polarity. K(σ) is E/g at w = ¼ from the exact pixel integrals of
// that model (0.10 px at σ 0.8 with h = 2: an error of up to 0.005 px, largest near phases 0.3 and
// 0.7). The pass subtracts E from each profile's position.
//
// σ comes from the edge's own profiles: ρ = Σ (v[k + 1] - v[k])² / (v[R] - v[-R])² over the pixels
// k = -R .. R about the one nearest the edge, R = ⌈h⌉ + 1, falls as σ grows; the table holds it
// averaged over the edge's phase, and blur_from_ratio() inverts it.
//
// The same window model gives the edge pass its correction for shading across an edge
// (edge_pass.hpp): with the levels on the two sides sloping by g₋ and g₊ grey/px across it, the
// window sum less h·(both level regions' means) falls short of the constant-level model's by
// (g₊ - g₋)·S(σ), S = h(G(h + 2) - G(h)) - 2G(h) with G(u) = ∫_0^u x·(Φ(x/σ') - ½) dx, σ'² = σ²
// + 1/12 (the pixel's box): h²/2 + h for a sharp edge; with h = 2, 4.34 px² at σ 0.8 and 4.47
// px² at σ 1.5 (the window truncates the blur: h²/2 + h + σ'²/2 only where h is a few σ').
//
// Set-up: the constructor computes the tables (erf and exp, no allocation); every lookup after is
// noexcept and allocation-free.
#pragma once

#include <array>

namespace kiloservo::detect {

class PixelLocking {
 public:
  // The detector's bounds of edge_window_px, within which the tables exist.
  static constexpr double kMinWindowPx = 1.0;
  static constexpr double kMaxWindowPx = 8.0;

  // `window_px`: h, the pass's half window.
  explicit PixelLocking(double window_px) noexcept;

  [[nodiscard]] double window_px() const noexcept { return h_; }
  // Whether the model holds: 2h whole (the window's end pixels then have weights w and 1 - w)
  // and h within the detector's bounds, 1 .. 8 px (else there are no tables).
  [[nodiscard]] bool applies() const noexcept { return applies_; }
  // R: the half width, in whole pixels, of the profile that measures the blur.
  [[nodiscard]] int reach_px() const noexcept { return reach_; }

  // σ in px from a measured ratio ρ (clamped to the table's range, 0.1 .. 4 px; NaN where the
  // model does not apply).
  [[nodiscard]] double blur_from_ratio(double ratio) const noexcept;
  // K(σ) and S(σ), interpolated in log σ (clamped to the table's range; where the model does
  // not apply, or σ is NaN, K is 0 and S the sharp edge's).
  struct Gains {
    double locking;  // K
    double shading;  // S, px²
  };
  [[nodiscard]] Gains gains(double sigma_px) const noexcept;
  [[nodiscard]] double gain(double sigma_px) const noexcept { return gains(sigma_px).locking; }

  static double shape(double w) noexcept { return (w - 0.5) * w * (1.0 - w); }

  // The model itself, for the tables and the tests: the pass's position error for a window of
  // half width `window_px` centred on the edge with first-pixel weight `w`, and the ratio ρ of an
  // edge at sub-pixel phase `phase` (-½ .. ½ from the nearest pixel's centre).
  static double model_error(double sigma_px, double window_px, double w) noexcept;
  static double model_ratio(double sigma_px, int reach_px, double phase) noexcept;
  // S for the optics' blur `sigma_px` (NaN or 0: a sharp edge).
  static double model_shading(double sigma_px, double window_px) noexcept;

 private:
  static constexpr int kSigmas = 64;
  double h_;
  int reach_;
  bool applies_;
  std::array<double, kSigmas> log_sigma_{};
  std::array<double, kSigmas> gain_{};
  std::array<double, kSigmas> shading_{};
  std::array<double, kSigmas> ratio_{};  // falling with σ
};

}  // namespace kiloservo::detect
