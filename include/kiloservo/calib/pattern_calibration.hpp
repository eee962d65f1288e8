// SPDX-License-Identifier: MIT
// Pattern calibration: the telecentric camera model from images of the product's lattice of
// known pitch, taken at one or several stage positions.
//
// Two steps, as Tsai's method adapted to parallel projection. (1) Linear: with the lattice
// indices (lattice_indexing.hpp) each centre is u = M·(i·pitch_x, j·pitch_y) + t_k, linear in
// the shared 2 × 2 matrix M and one translation per image, solved by least squares; M gives
// µm/px along x and y, rotation and skew (telecentric_camera.hpp). (2) Nonlinear: Levenberg–
// Marquardt over um_per_px_x, um_per_px_y, rotation, skew, k1, the principal point and one
// product translation per image, minimising the image residual of the full model with radial
// distortion. The standard deviations come from the covariance σ²·(JᵀJ)⁻¹ at the optimum
// (σ² the residual variance per coordinate).
//
// Observability. The principal point acts only through the distortion, and both trade with the
// translations and the scale when the view is narrow (a 75 px strip): a parameter whose
// standard deviation says the images cannot fix it is held at its neutral value (k1 = 0, the
// principal point at the image centre), the rest refitted, and a warning says so:
//   k1 is not observable when σ(k1)·R — the uncertainty of the corner displacement — exceeds
//   `max_k1_corner_std_px`; the principal point when σ exceeds `max_principal_point_std_px`
//   (or k1 is held at 0, which leaves it undefined).
// A single line of features — every image a row (a strip one feature high) or every image a
// column — shows the scale along that axis only: the pixels are taken as square and unskewed
// (um_per_px_y = um_per_px_x, skew 0, in both steps), and a warning says so.
//
// Set-up code: allocates; every bad input is an Error naming it.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "kiloservo/calib/lattice_indexing.hpp"
#include "kiloservo/calib/telecentric_camera.hpp"
#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/image.hpp"
#include "kiloservo/core/vec2.hpp"
#include "kiloservo/detect/feature_detector.hpp"

namespace kiloservo::calib {

struct CalibrationOptions {
  double pitch_x_um = 240.0;
  double pitch_y_um = 115.0;
  // Pixels this far from square mean the pitch given does not match the pattern.
  double max_aspect_ratio = 1.25;
  double max_k1_corner_std_px = 0.05;
  double max_principal_point_std_px = 20.0;
  int max_iterations = 200;
  // Distortion bends a feature's edges: the crossing of straight lines fitted to them is not the
  // image of its centre (0.04 px at 300 px from the centre when the corners move 2 px, enough
  // for 120 ppm of scale). With the features' sizes the model follows the detector instead:
  // straight lines through the distorted edges, `corner_margin_px` short of the corners, and the
  // mean of their four crossings.
  bool model_edge_fit_centre = true;
  double corner_margin_px = 3.0;
  LatticeIndexingOptions indexing;
};

// The detected centres of one image.
struct CalibrationView {
  std::string name;  // for messages
  std::vector<Vec2> centres_px;
  // Optional: each feature's width and height (px). With them the model predicts the centre the
  // edge-fit detector measures on a distorted feature (see CalibrationOptions).
  std::vector<Vec2> sizes_px;
};

struct ParameterStd {
  double um_per_px_x = 0, um_per_px_y = 0, rotation_deg = 0, skew_deg = 0, k1 = 0;
  double principal_point_x = 0, principal_point_y = 0;
};

struct CalibrationResult {
  CameraParams params;
  ParameterStd std;              // 0 for a parameter held fixed
  double rms_residual_px = 0.0;  // RMS length of the residual vectors
  double max_residual_px = 0.0;
  CameraParams linear;  // the first, linear estimate (no distortion)
  bool k1_estimated = true;
  bool principal_point_estimated = true;
  int points = 0;    // centres used
  int rejected = 0;  // centres off the lattice
  int iterations = 0;
  std::vector<std::string> warnings;
  std::vector<Vec2> translations_um;  // per image: product point at the principal point
};

Error validate(const CalibrationOptions& options);

Expected<CalibrationResult> calibrate(std::span<const CalibrationView> views, int width_px,
                                      int height_px, const CalibrationOptions& options);

// Detects the features of each image (edge-fit, with `detector`'s gates and windows) and
// calibrates from them. All images must have the same size.
Expected<CalibrationResult> calibrate_images(std::span<const ConstGrayView> images,
                                             std::span<const std::string> names,
                                             const CalibrationOptions& options,
                                             const detect::DetectorConfig& detector = {});

}  // namespace kiloservo::calib
