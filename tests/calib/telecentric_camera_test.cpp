// SPDX-License-Identifier: MIT
#include "kiloservo/calib/telecentric_camera.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "kiloservo/core/random.hpp"

namespace kiloservo::calib {
namespace {

TEST(TelecentricCamera, RotationIsTheImageAngleOfTheProductXAxis) {
  CameraParams p;
  p.rotation_deg = 30.0;
  auto cam = TelecentricCamera::create(p);
  ASSERT_TRUE(cam);
  const Vec2 d = cam->to_image({100.0, 0.0}) - cam->to_image({0.0, 0.0});
  EXPECT_NEAR(std::atan2(d.y, d.x) * 180.0 / std::numbers::pi, 30.0, 1e-12);
  EXPECT_NEAR(norm(d), 100.0 / 3.08, 1e-12);
}

TEST(TelecentricCamera, SkewTiltsTheImageOfTheYAxis) {
  CameraParams p;
  p.skew_deg = 1.0;
  p.um_per_px_y = 2.0;
  auto cam = TelecentricCamera::create(p);
  ASSERT_TRUE(cam);
  const Vec2 dy = cam->to_image({0.0, 10.0}) - cam->to_image({0.0, 0.0});
  EXPECT_NEAR(dy.y, 5.0, 1e-12);
  EXPECT_NEAR(std::atan2(dy.x, dy.y) * 180.0 / std::numbers::pi, 1.0, 1e-12);
}

TEST(TelecentricCamera, DistortionFollowsTheDesignConvention) {
  CameraParams p;
  p.k1 = 0.05;
  p.principal_point_px = {309.0, 37.0};
  p.distortion_radius_px = TelecentricCamera::diagonal_radius_px(619, 75);
  auto cam = TelecentricCamera::create(p);
  ASSERT_TRUE(cam);
  const Vec2 q{600.0, 70.0};
  const Vec2 r = q - p.principal_point_px;
  const double R = p.distortion_radius_px;
  const Vec2 expected = p.principal_point_px + (1.0 + 0.05 * dot(r, r) / (R * R)) * r;
  const Vec2 u = cam->distort(q);
  EXPECT_NEAR(u.x, expected.x, 1e-12);
  EXPECT_NEAR(u.y, expected.y, 1e-12);
}

TEST(TelecentricCamera, ImageAndProductMappingsAreInverse) {
  Xoshiro256pp rng(99);
  for (int trial = 0; trial < 200; ++trial) {
    CameraParams p;
    p.um_per_px_x = rng.uniform(1, 5);
    p.um_per_px_y = rng.uniform(1, 5);
    p.rotation_deg = rng.uniform(-180, 180);
    p.skew_deg = rng.uniform(-2, 2);
    p.k1 = rng.uniform(-0.11, 0.3);  // where the scene validation accepts it
    p.principal_point_px = {rng.uniform(300, 320), rng.uniform(30, 45)};
    p.distortion_radius_px = TelecentricCamera::diagonal_radius_px(619, 75);
    auto cam = TelecentricCamera::create(p);
    ASSERT_TRUE(cam);
    const Vec2 u{rng.uniform(0, 619), rng.uniform(0, 75)};
    const Vec2 back = cam->to_image(cam->to_product(u));
    EXPECT_NEAR(back.x, u.x, 1e-9) << "trial " << trial;
    EXPECT_NEAR(back.y, u.y, 1e-9) << "trial " << trial;
  }
}

TEST(TelecentricCamera, InvalidParametersAreAllReported) {
  CameraParams p;
  p.um_per_px_x = 0.0;
  p.k1 = 0.5;
  auto cam = TelecentricCamera::create(p);
  ASSERT_FALSE(cam);
  ASSERT_EQ(cam.error().messages().size(), 2U);
  EXPECT_EQ(cam.error().messages()[0], "camera model: um_per_px_x = 0.0: must be > 0");
  EXPECT_EQ(cam.error().messages()[1], "camera model: k1 = 0.5: must be in [-0.3, 0.3]");
}

}  // namespace
}  // namespace kiloservo::calib
