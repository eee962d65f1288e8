// SPDX-License-Identifier: MIT
// The centre method of the paper, section 3.2, exactly as written.
//
// From a feature's pixel-accurate bounding box (OpenCV's Rect: first column x, width in pixels):
// the columns hx[1] = box.x + 0.2·box.width and hx[2] = box.x + 0.8·box.width (integer, as the
// original's integer Rect arithmetic gives); on each, near the box's top and bottom rows, the
// maximum of the gradient norm |l(j+1) - l(j-1)| / 2, refined by the parabola through it and its
// two neighbours, (a - c) / (2(a - 2b + c)); the same on the columns hx - 1 and hx + 1, and the
// three averaged. The four points (hx[1], top), (hx[2], top), (hx[1], bottom), (hx[2], bottom)
// give two lines through opposite points — the diagonals — and their crossing is the centre.
//
// Read literally, nothing in this locates a vertical edge: the centre's x is where the diagonals
// cross, midway between hx[1] and hx[2], i.e. the box's pixel-accurate centre. Its error is the
// quantisation of the thresholded box (uniform over a pixel for a random position, RMS ≈ 0.3 px
// in x), which is the accuracy the paper reports. The y is sub-pixel, but carries the parabola's
// phase-dependent bias (see subpixel_edge.hpp).
//
// Real-time contract: noexcept, no allocation.
#pragma once

#include <array>

#include "kiloservo/core/image.hpp"
#include "kiloservo/core/vec2.hpp"
#include "kiloservo/detect/labelling.hpp"

namespace kiloservo::detect {

struct PaperCentre {
  Vec2 centre_px;
  std::array<Vec2, 4> points_px;  // top at hx[1], top at hx[2], bottom at hx[1], bottom at hx[2]
  bool valid = false;
};

PaperCentre paper_centre(ConstGrayView image, const Box& box) noexcept;

}  // namespace kiloservo::detect
