// SPDX-License-Identifier: MIT
// The detector's results as text: CSV (DESIGN.md: `image,index,x,y,width,height,quality`, x, y
// the sub-pixel centre, width and height the box in px) and JSON (everything a Feature holds).
// Not for the per-frame path: it allocates.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "kiloservo/detect/feature_detector.hpp"

namespace kiloservo::detect {

struct ImageDetections {
  std::string image;  // as named on the command line
  DetectStatus status = DetectStatus::ok;
  int threshold = 0;
  Polarity polarity = Polarity::bright;
  std::vector<Feature> features;
  double contrast_grey = 0.0;  // OtsuResult::contrast()
  double separation = 0.0;     // OtsuResult::separation()
  bool shaded = false;         // DetectorWorkspace::shaded(): the threshold followed the shading
};

std::string detections_csv(std::span<const ImageDetections> images);
std::string detections_json(std::span<const ImageDetections> images, Method method);

const char* to_string(Method method) noexcept;
const char* to_string(Polarity polarity) noexcept;

}  // namespace kiloservo::detect
