// SPDX-License-Identifier: MIT
// TelecentricCamera: the parallel-projection camera model of a microscope with a small depth
// of focus (the paper's section 3.3), with radial distortion.
//
// A product displacement d_um (µm, relative to the product point seen at the principal point)
// maps to the undistorted image point  q = c + A·d_um,  A = R(rotation)·[[1/sx, tan(skew)/sy],
// [0, 1/sy]]: sx, sy are µm per pixel along the product's x and y axes, `rotation_deg` is the
// angle of the product's +x axis in the image (atan2(dy_px, dx_px), y down), and `skew_deg`
// tilts the image of the product's +y axis towards +x (the imaged axes meet at 90° − skew).
// Radial distortion about c (DESIGN.md):  u = c + (q − c)·(1 + k1·|q − c|²/R²),  R = half the
// image diagonal. All mappings are noexcept and allocate nothing; create() validates.
#pragma once

#include <array>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/vec2.hpp"

namespace kiloservo::calib {

struct CameraParams {
  double um_per_px_x = 3.08;
  double um_per_px_y = 3.08;
  double rotation_deg = 0.0;
  double skew_deg = 0.0;
  double k1 = 0.0;
  Vec2 principal_point_px{309.0, 37.0};
  double distortion_radius_px = 0.5 * 622.5344;  // R: half the image diagonal
};

// A row-major 2 × 2 matrix.
struct Mat2 {
  double a = 1.0, b = 0.0, c = 0.0, d = 1.0;
  [[nodiscard]] constexpr Vec2 operator*(Vec2 v) const noexcept {
    return {a * v.x + b * v.y, c * v.x + d * v.y};
  }
  [[nodiscard]] constexpr double det() const noexcept { return a * d - b * c; }
  [[nodiscard]] constexpr Mat2 inverse() const noexcept {
    const double k = 1.0 / det();
    return {d * k, -b * k, -c * k, a * k};
  }
};

class TelecentricCamera {
 public:
  // Half the diagonal of a width × height image, the R of the distortion convention.
  static double diagonal_radius_px(int width_px, int height_px) noexcept;
  static Expected<TelecentricCamera> create(const CameraParams& params);

  [[nodiscard]] const CameraParams& params() const noexcept { return params_; }
  // The linear part: product µm → undistorted image px, and its inverse.
  [[nodiscard]] const Mat2& product_to_image() const noexcept { return a_; }
  [[nodiscard]] const Mat2& image_to_product() const noexcept { return a_inv_; }

  [[nodiscard]] Vec2 distort(Vec2 q_px) const noexcept;
  // Inverse of distort(): safeguarded Newton on the radius, at most 60 steps (5 in practice).
  [[nodiscard]] Vec2 undistort(Vec2 u_px) const noexcept;
  [[nodiscard]] Vec2 to_image(Vec2 d_product_um) const noexcept;
  [[nodiscard]] Vec2 to_product(Vec2 u_image_px) const noexcept;

 private:
  explicit TelecentricCamera(const CameraParams& params);
  CameraParams params_;
  Mat2 a_;
  Mat2 a_inv_;
  double k1_over_r2_ = 0.0;
};

}  // namespace kiloservo::calib
