// SPDX-License-Identifier: MIT
#include "kiloservo/detect/overlay.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace kiloservo::detect {
namespace {

void put(GrayView out, int x, int y, std::uint8_t g) {
  if (x >= 0 && y >= 0 && x < out.width() && y < out.height()) out(x, y) = g;
}

// A point of image coordinates (pixel centres at integers) in the scaled panel.
int scaled(double v, int scale) { return static_cast<int>(std::lround((v + 0.5) * scale - 0.5)); }

}  // namespace

Image draw_overlay(ConstGrayView image, int threshold, Polarity polarity,
                   std::span<const Feature> features, std::span<const Vec2> edge_points, int scale,
                   const ShadingField* shading) {
  scale = std::max(scale, 1);
  const int w = image.width() * scale;
  const int h = image.height() * scale;
  const int gap = 2 * scale;
  Image out(w, 2 * h + gap, 128);
  GrayView view = out.view();
  const bool above = polarity != Polarity::dark;
  std::vector<std::uint8_t> thresholds(static_cast<std::size_t>(image.width()),
                                       static_cast<std::uint8_t>(std::clamp(threshold, 0, 255)));
  for (int y = 0; y < h; ++y) {
    if (shading != nullptr && y % scale == 0) {
      shading->row_thresholds(y / scale, 0, image.width(), thresholds.data());
    }
    for (int x = 0; x < w; ++x) {
      const std::uint8_t g = image(x / scale, y / scale);
      view(x, y) = ((g > thresholds[static_cast<std::size_t>(x / scale)]) == above) ? 255 : 0;
      view(x, y + h + gap) = static_cast<std::uint8_t>(32 + g / 2);  // dimmed: marks stand out
    }
  }
  GrayView lower = view.sub(0, h + gap, w, h);
  for (const Feature& f : features) {
    const Box& b = f.box;
    const int x0 = b.x * scale - 1, x1 = (b.x + b.width) * scale;
    const int y0 = b.y * scale - 1, y1 = (b.y + b.height) * scale;
    for (int x = x0; x <= x1; ++x) {
      put(lower, x, y0, 255);
      put(lower, x, y1, 255);
    }
    for (int y = y0; y <= y1; ++y) {
      put(lower, x0, y, 255);
      put(lower, x1, y, 255);
    }
    const int cx = scaled(f.centre_px.x, scale), cy = scaled(f.centre_px.y, scale);
    for (int d = -3 * scale; d <= 3 * scale; ++d) {
      put(lower, cx + d, cy, 0);
      put(lower, cx, cy + d, 0);
    }
  }
  for (const Vec2& p : edge_points) {
    put(lower, scaled(p.x, scale), scaled(p.y, scale), 0);
  }
  return out;
}

}  // namespace kiloservo::detect
