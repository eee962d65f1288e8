// SPDX-License-Identifier: MIT
#include "kiloservo/calib/telecentric_camera.hpp"

#include <cmath>
#include <numbers>
#include <string>

#include "kiloservo/io/config_schema.hpp"

namespace kiloservo::calib {

double TelecentricCamera::diagonal_radius_px(int width_px, int height_px) noexcept {
  return 0.5 * std::hypot(static_cast<double>(width_px), static_cast<double>(height_px));
}

Expected<TelecentricCamera> TelecentricCamera::create(const CameraParams& p) {
  Error errors;
  auto check = [&](bool ok, const std::string& name, double value, const std::string& rule) {
    if (!ok) errors.add("camera model: " + name + " = " + io::format_number(value) + ": " + rule);
  };
  check(std::isfinite(p.um_per_px_x) && p.um_per_px_x > 0, "um_per_px_x", p.um_per_px_x,
        "must be > 0");
  check(std::isfinite(p.um_per_px_y) && p.um_per_px_y > 0, "um_per_px_y", p.um_per_px_y,
        "must be > 0");
  check(std::isfinite(p.rotation_deg) && std::abs(p.rotation_deg) <= 180, "rotation_deg",
        p.rotation_deg, "must be in [-180, 180]");
  check(std::isfinite(p.skew_deg) && std::abs(p.skew_deg) <= 10, "skew_deg", p.skew_deg,
        "must be in [-10, 10]");
  // Beyond |k1| = 1/3 the distortion folds over inside the image and has no inverse.
  check(std::isfinite(p.k1) && std::abs(p.k1) <= 0.3, "k1", p.k1, "must be in [-0.3, 0.3]");
  check(std::isfinite(p.principal_point_px.x), "principal_point_x", p.principal_point_px.x,
        "must be finite");
  check(std::isfinite(p.principal_point_px.y), "principal_point_y", p.principal_point_px.y,
        "must be finite");
  check(std::isfinite(p.distortion_radius_px) && p.distortion_radius_px > 0, "distortion radius",
        p.distortion_radius_px, "must be > 0");
  if (!errors.empty()) return errors;
  return TelecentricCamera(p);
}

TelecentricCamera::TelecentricCamera(const CameraParams& p) : params_(p) {
  const double theta = p.rotation_deg * std::numbers::pi / 180.0;
  const double skew = p.skew_deg * std::numbers::pi / 180.0;
  const double cs = std::cos(theta);
  const double sn = std::sin(theta);
  // R(θ)·[[1/sx, tan(skew)/sy], [0, 1/sy]]
  const double m00 = 1.0 / p.um_per_px_x;
  const double m01 = std::tan(skew) / p.um_per_px_y;
  const double m11 = 1.0 / p.um_per_px_y;
  a_ = Mat2{cs * m00, cs * m01 - sn * m11, sn * m00, sn * m01 + cs * m11};
  a_inv_ = a_.inverse();
  k1_over_r2_ = p.k1 / (p.distortion_radius_px * p.distortion_radius_px);
}

Vec2 TelecentricCamera::distort(Vec2 q) const noexcept {
  const Vec2 r = q - params_.principal_point_px;
  return params_.principal_point_px + (1.0 + k1_over_r2_ * dot(r, r)) * r;
}

Vec2 TelecentricCamera::undistort(Vec2 u) const noexcept {
  const Vec2 rd = u - params_.principal_point_px;
  const double rho_d = norm(rd);
  if (k1_over_r2_ == 0.0 || rho_d == 0.0) return u;
  // Solve f(rho) = rho·(1 + k·rho²) - rho_d = 0 by Newton's method kept inside a bracket
  // [lo, hi] with f(lo) <= 0 <= f(hi), bisecting when a step leaves it. For k < 0, f rises
  // only up to rho = 1/sqrt(-3k): beyond that the distortion has folded over (no inverse),
  // and the result is clamped there.
  const double k = k1_over_r2_;
  auto f = [&](double rho) { return rho * (1.0 + k * rho * rho) - rho_d; };
  double lo = 0.0;
  double hi = rho_d;
  if (k < 0.0) {
    lo = rho_d;
    hi = 1.0 / std::sqrt(-3.0 * k);
    if (f(hi) <= 0.0) return params_.principal_point_px + (hi / rho_d) * rd;
  }
  double rho = k > 0.0 ? rho_d / (1.0 + k * rho_d * rho_d) : rho_d;
  for (int i = 0; i < 60; ++i) {
    const double fr = f(rho);
    if (fr <= 0.0)
      lo = rho;
    else
      hi = rho;
    const double df = 1.0 + 3.0 * k * rho * rho;
    double next = rho - fr / df;
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    if (std::abs(next - rho) <= 1e-15 * rho_d) {
      rho = next;
      break;
    }
    rho = next;
  }
  return params_.principal_point_px + (rho / rho_d) * rd;
}

Vec2 TelecentricCamera::to_image(Vec2 d_product_um) const noexcept {
  return distort(params_.principal_point_px + a_ * d_product_um);
}

Vec2 TelecentricCamera::to_product(Vec2 u_image_px) const noexcept {
  return a_inv_ * (undistort(u_image_px) - params_.principal_point_px);
}

}  // namespace kiloservo::calib
