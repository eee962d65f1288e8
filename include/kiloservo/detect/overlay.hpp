// SPDX-License-Identifier: MIT
// An overlay for people: the paper's Figure 3 and more, as one greyscale image.
//
// Top half: the thresholded image (Figure 3a). Bottom half: the camera image, dimmed, with each
// reported feature's box (Figure 3b), its edge points and a cross at its centre; both scaled up
// by `scale` (nearest neighbour) so that sub-pixel marks can be placed between pixel centres.
// Set-up/diagnostic code: it allocates.
#pragma once

#include <span>

#include "kiloservo/core/image.hpp"
#include "kiloservo/core/vec2.hpp"
#include "kiloservo/detect/feature_detector.hpp"

namespace kiloservo::detect {

// `shading`: where the detection's threshold followed the shading (DetectorWorkspace::shaded()),
// its thresholds instead of `threshold`.
Image draw_overlay(ConstGrayView image, int threshold, Polarity polarity,
                   std::span<const Feature> features, std::span<const Vec2> edge_points,
                   int scale = 4, const ShadingField* shading = nullptr);

}  // namespace kiloservo::detect
