// SPDX-License-Identifier: MIT
// The exact 1-D profile of a blurred, pixel-integrated, motion-averaged step edge.
//
// An edge at position a (the indicator of x > a), blurred by a Gaussian of σ px, integrated over
// the pixel [u - ½, u + ½] and averaged while the edge moves uniformly from a + s0 to a + s1:
//   P(u) = 1/(s1 - s0) ∫ [G1(u + ½ - a - s) - G1(u - ½ - a - s)] ds
// with G1(x) = σ·F1(x/σ), F1 = ∫Φ = tΦ(t) + φ(t), and G2(x) = σ²·F2(x/σ), F2 = ∫F1 =
// ((t² + 1)Φ(t) + tφ(t))/2, so the integral is closed form. σ = 0 is the sharp limit
// (G1 = max(x, 0), G2 = max(x, 0)²/2). All functions are noexcept and allocate nothing.
#pragma once

#include <algorithm>
#include <cmath>
#include <numbers>

namespace kiloservo::sim::detail {

inline double normal_cdf(double t) noexcept {
  return 0.5 * std::erfc(-t * std::numbers::sqrt2 * 0.5);
}
inline double normal_pdf(double t) noexcept {
  return std::exp(-0.5 * t * t) * (0.5 * std::numbers::sqrt2 * std::numbers::inv_sqrtpi);
}

// Beyond this many σ the Gaussian's tail (Φ(-6.5) = 4e-11) is below the renderer's float
// coverage resolution: Φ is taken as 0 or 1 there.
inline constexpr double kTailSigmas = 6.5;

inline double g1(double x, double sigma) noexcept {
  if (sigma <= 0.0 || x >= kTailSigmas * sigma) return std::max(x, 0.0);
  if (x <= -kTailSigmas * sigma) return 0.0;
  const double t = x / sigma;
  return sigma * (t * normal_cdf(t) + normal_pdf(t));
}

inline double g2(double x, double sigma) noexcept {
  if (sigma <= 0.0) return x > 0.0 ? 0.5 * x * x : 0.0;
  if (x >= kTailSigmas * sigma) return 0.5 * (x * x + sigma * sigma);
  if (x <= -kTailSigmas * sigma) return 0.0;
  const double t = x / sigma;
  return 0.5 * sigma * sigma * ((t * t + 1.0) * normal_cdf(t) + t * normal_pdf(t));
}

// Pixel u's share of the step x > a (static edge).
inline double step_pixel(double u, double a, double sigma) noexcept {
  return g1(u + 0.5 - a, sigma) - g1(u - 0.5 - a, sigma);
}

// Pixel u's share of the step x > a + s, averaged over s uniform in [s0, s1].
inline double moving_step_pixel(double u, double a, double s0, double s1, double sigma) noexcept {
  const double d = s1 - s0;
  // Below 1e-4 px of travel the closed form loses digits; the midpoint is exact to ~1e-10.
  if (std::abs(d) < 1e-4) return step_pixel(u, a + 0.5 * (s0 + s1), sigma);
  const double hi = u + 0.5 - a;
  const double lo = u - 0.5 - a;
  return (g2(hi - s0, sigma) - g2(hi - s1, sigma) - g2(lo - s0, sigma) + g2(lo - s1, sigma)) / d;
}

// Pixel (a unit square)'s share of the blurred half-plane d > 0, where d is the signed distance
// (px) to a straight edge: d0 at the pixel's centre, unit normal (±c, ±s) in pixel axes. The
// square projects onto the normal as the convolution of two boxes of widths c and s, so the
// integral is a second difference of g2 (a first difference of g1 when s or c vanishes).
inline double half_plane_pixel(double d0, double c, double s, double sigma) noexcept {
  const double wide = std::max(c, s);
  const double narrow = std::min(c, s);
  // Below 1e-4 the trapezoid is a box to ~1e-9, and the second difference would lose digits.
  if (narrow < 1e-4) return (g1(d0 + 0.5 * wide, sigma) - g1(d0 - 0.5 * wide, sigma)) / wide;
  const double outer = 0.5 * (wide + narrow);
  const double inner = 0.5 * (wide - narrow);
  return ((g2(d0 + outer, sigma) - g2(d0 + inner, sigma)) -
          (g2(d0 - inner, sigma) - g2(d0 - outer, sigma))) /
         (wide * narrow);
}

// The coverage of the interval [centre - half, centre + half], moving by `motion` over the
// exposure (centred on mid-exposure), for pixels u = from .. to, written to out[u]: the
// difference of the two edges' moving_step_pixel(), with each pixel boundary's antiderivative
// evaluated once and shared by the two pixels it separates (half the erfc/exp calls). Pixels
// whose support lies inside the feature beyond the blur tail and the travel are exactly 1.
inline void interval_profile(float* out, int from, int to, double centre, double half,
                             double motion, double sigma) noexcept {
  const double settle = kTailSigmas * sigma + 0.5 * std::abs(motion) + 0.5;
  const double inner_lo = centre - half + settle;
  const double inner_hi = centre + half - settle;
  const double a = centre - half;  // the rising edge
  const double b = centre + half;  // the falling edge
  const double s0 = -0.5 * motion;
  const double s1 = 0.5 * motion;
  const bool moving = std::abs(s1 - s0) >= 1e-4;
  const double mid = 0.5 * (s0 + s1);
  // At boundary x: the antiderivative of the pixel-integrated profile (moving: over the travel,
  // not yet divided by it), rising edge minus falling edge.
  const auto boundary = [&](double x) noexcept {
    if (!moving) return g1(x - a - mid, sigma) - g1(x - b - mid, sigma);
    return (g2(x - a - s0, sigma) - g2(x - a - s1, sigma)) -
           (g2(x - b - s0, sigma) - g2(x - b - s1, sigma));
  };
  const double scale = moving ? 1.0 / (s1 - s0) : 1.0;
  bool have_left = false;
  double left = 0.0;
  for (int u = from; u <= to; ++u) {
    const double ud = static_cast<double>(u);
    if (ud >= inner_lo && ud <= inner_hi) {
      out[u] = 1.0F;
      have_left = false;
      continue;
    }
    if (!have_left) left = boundary(ud - 0.5);
    const double right = boundary(ud + 0.5);
    out[u] = static_cast<float>((right - left) * scale);
    left = right;
    have_left = true;
  }
}

}  // namespace kiloservo::sim::detail
