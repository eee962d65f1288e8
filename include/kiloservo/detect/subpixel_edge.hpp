// SPDX-License-Identifier: MIT
// Sub-pixel position of a blurred step edge along a line of pixels.
//
// parabola_peak_offset() is the paper's estimator (section 3.2, eq. 3): the vertex of the parabola
// through three samples of the gradient norm. Its bias depends on the blur and on where the edge
// falls within a pixel (up to a few hundredths of a pixel for σ ≈ 0.8 px), and it does not
// average out along an axis-aligned edge, where every column has the same phase.
//
// area_edge_position() is the estimator edge-fit uses: the area between the profile and the
// midpoint level M = (B + F)/2 over a window [L, R] around the edge (B the substrate level, F the
// feature level, C = F - B signed). A pixel's value is the integral of the blurred step over its
// area, so the pixels tile the line, and for any point-spread function symmetric about the edge
//   ∫_L^R (I - B) du = C·(R - a)      (feature on the +u side)
// holds exactly once the window contains the blur, giving a = (L + R)/2 - ∫_L^R (I - M) du / C
// with no phase-dependent bias at all. The tails cut off by a narrow window cancel to first order
// when the window is centred on the edge, which is why edge-fit re-centres it on its first line.
// The price is noise: every pixel in the window carries weight 1 (see the Cramér–Rao comparison
// in bench/detect_accuracy.cpp), so the window is kept as small as the blur allows.
//
// Real-time contract: inline, noexcept, no allocation.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>

namespace kiloservo::detect {

// The vertex of the parabola through (-1, a), (0, b), (1, c): (a - c) / (2(a - 2b + c)), in [-1,
// 1]; 0 when the three points are collinear.
constexpr double parabola_peak_offset(double a, double b, double c) noexcept {
  const double denominator = 2.0 * (a - 2.0 * b + c);
  if (denominator == 0.0) return 0.0;
  const double offset = (a - c) / denominator;
  return offset < -1.0 ? -1.0 : (offset > 1.0 ? 1.0 : offset);
}

// A line of pixels: sample u (an integer coordinate along the line) is origin[u * step], valid for
// u in [first, last]; coordinates outside are beyond the image.
struct PixelLine {
  const std::uint8_t* origin = nullptr;
  std::ptrdiff_t step = 1;
  int first = 0;
  int last = -1;

  [[nodiscard]] double at(int u) const noexcept { return origin[u * step]; }
  [[nodiscard]] bool inside(int u) const noexcept { return u >= first && u <= last; }
};

// The window integral ∫_L^R I du with each pixel constant over [u - ½, u + ½], split into the part
// inside the image (`inside`, and its length `inside_length`) and the length beyond it.
struct WindowSum {
  double inside = 0.0;
  double inside_length = 0.0;
  double outside_length = 0.0;
};

// floor() for the moderate coordinates of an image, without a library call.
constexpr int floor_int(double v) noexcept {
  const int i = static_cast<int>(v);
  return v < i ? i - 1 : i;
}

inline WindowSum window_sum(const PixelLine& line, double lo, double hi) noexcept {
  WindowSum sum;
  // Pixel u covers [u - ½, u + ½]: the first and last pixels are partial, the rest whole.
  const int u0 = floor_int(lo + 0.5);
  const int u1 = floor_int(hi + 0.5);
  const auto add = [&](int u, double w) {
    if (w <= 0.0) return;
    if (line.inside(u)) {
      sum.inside += w * line.at(u);
      sum.inside_length += w;
    } else {
      sum.outside_length += w;
    }
  };
  if (u0 == u1) {
    add(u0, hi - lo);
    return sum;
  }
  add(u0, u0 + 0.5 - lo);
  if (u0 + 1 >= line.first && u1 - 1 <= line.last) {
    double whole = 0.0;
    const std::uint8_t* p = line.origin + (u0 + 1) * line.step;
    for (int u = u0 + 1; u < u1; ++u, p += line.step) whole += *p;
    sum.inside += whole;
    sum.inside_length += u1 - u0 - 1;
  } else {
    for (int u = u0 + 1; u < u1; ++u) add(u, 1.0);
  }
  add(u1, hi - (u1 - 0.5));
  return sum;
}

// The edge position from a window sum over [lo, hi]: `substrate` is used for the part beyond the
// image, `contrast` = F - B (signed), `feature_after` says the feature lies on the +u side.
inline double area_edge_position(const WindowSum& sum, double lo, double hi, double substrate,
                                 double feature, bool feature_after) noexcept {
  const double contrast = feature - substrate;
  const double midpoint = 0.5 * (substrate + feature);
  const double excess = sum.inside + substrate * sum.outside_length - midpoint * (hi - lo);
  const double centre = 0.5 * (lo + hi);
  return feature_after ? centre - excess / contrast : centre + excess / contrast;
}

// The first crossing of `level` from the substrate side, searching u = from, from + dir, ...,
// up to `to`: linear interpolation between the two samples that straddle it. NaN if none.
// Samples past the level before the first on the substrate side are skipped: there the search
// starts on a neighbour (beside a rotated feature's box, the next row's feature reaches into it).
inline double level_crossing(const PixelLine& line, int from, int to, int dir, double level,
                             bool rising) noexcept {
  double previous = NAN;
  for (int u = from; dir > 0 ? u <= to : u >= to; u += dir) {
    if (!line.inside(u)) continue;
    const double g = line.at(u);
    const bool reached = rising ? g > level : g < level;
    if (reached && !std::isnan(previous)) {
      const double t = (level - previous) / (g - previous);
      return (u - dir) + dir * t;
    }
    if (!reached) previous = g;
  }
  return NAN;
}

}  // namespace kiloservo::detect
