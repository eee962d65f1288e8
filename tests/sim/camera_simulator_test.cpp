// SPDX-License-Identifier: MIT
// The renderer is the yardstick, so it is checked against independent computations: a
// slice-by-slice integral of the pixel kernel over the feature polygon, an image-plane-blur
// integral for distortion, exact overlaps for sharp edges, and intensity centroids.
#include "kiloservo/sim/camera_simulator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "allocation_counter.hpp"
#include "kiloservo/core/random.hpp"

namespace kiloservo::sim {
namespace {

// A small camera seeing one feature (or a few), for the expensive reference integrals.
SceneConfig small_scene(double sigma_px, double rotation_deg = 0.0) {
  SceneConfig s;
  s.camera.width_px = 72;
  s.camera.height_px = 48;
  s.camera.rotation_deg = rotation_deg;
  s.optics.blur_sigma_px = sigma_px;
  s.sensor.read_noise_grey = 0.0;
  s.pattern.feature_width_um = 110.0;
  s.pattern.feature_height_um = 60.0;
  s.pattern.pitch_x_um = 900.0;
  s.pattern.pitch_y_um = 700.0;
  s.pattern.offset_x_um = 0.0;
  s.pattern.offset_y_um = 0.0;
  return s;
}

CameraSimulator make(const SceneConfig& scene) {
  auto sim = CameraSimulator::create(scene);
  EXPECT_TRUE(sim.has_value()) << (sim ? "" : sim.error().what());
  return std::move(sim.value());
}

double coverage_at(const CameraSimulator& sim, int x, int y) {
  return sim.coverage()[static_cast<std::size_t>(y * sim.width() + x)];
}

// Φ and its integral, written out here so the reference shares no code with the renderer.
double phi_cdf(double t) { return 0.5 * (1.0 + std::erf(t / std::numbers::sqrt2)); }
double phi_pdf(double t) { return std::exp(-0.5 * t * t) / std::sqrt(2.0 * std::numbers::pi); }
// ∫_{-∞}^{X} [Φ((x - lo)/σ) - Φ((x - hi)/σ)] dx: the pixel kernel along x integrated up to X.
double kernel_integral(double X, double lo, double hi, double sigma) {
  auto f = [&](double d) {
    if (sigma == 0.0) return std::max(d, 0.0);
    const double t = d / sigma;
    return sigma * (t * phi_cdf(t) + phi_pdf(t));
  };
  return f(X - lo) - f(X - hi);
}

// Reference pixel value for a convex polygon (image px) under Gaussian blur σ: the kernel's
// x-integral in closed form on each horizontal slice, and the slices by composite
// Gauss–Legendre between the polygon's vertex heights.
double polygon_pixel(const std::vector<Vec2>& poly, int u, int v, double sigma) {
  double ymin = 1e300, ymax = -1e300;
  std::vector<double> breaks;
  for (const Vec2 p : poly) {
    ymin = std::min(ymin, p.y);
    ymax = std::max(ymax, p.y);
    breaks.push_back(p.y);
  }
  const double reach = 9.0 * sigma + 0.5;
  const double lo = std::max(ymin, v - reach);
  const double hi = std::min(ymax, v + reach);
  if (lo >= hi) return 0.0;
  breaks.push_back(lo);
  breaks.push_back(hi);
  std::sort(breaks.begin(), breaks.end());
  static const double gx[5] = {-0.9061798459386640, -0.5384693101056831, 0.0, 0.5384693101056831,
                               0.9061798459386640};
  static const double gw[5] = {0.2369268850561891, 0.4786286704993665, 0.5688888888888889,
                               0.4786286704993665, 0.2369268850561891};
  double total = 0.0;
  for (std::size_t b = 0; b + 1 < breaks.size(); ++b) {
    const double a0 = std::max(lo, breaks[b]);
    const double a1 = std::min(hi, breaks[b + 1]);
    if (a1 <= a0) continue;
    const int pieces = std::max(1, static_cast<int>(std::ceil((a1 - a0) / 0.1)));
    const double h = (a1 - a0) / pieces;
    for (int k = 0; k < pieces; ++k) {
      for (int g = 0; g < 5; ++g) {
        const double y = a0 + h * (k + 0.5 + 0.5 * gx[g]);
        double xl = 1e300, xr = -1e300;
        for (std::size_t e = 0; e < poly.size(); ++e) {
          const Vec2 p = poly[e];
          const Vec2 q = poly[(e + 1) % poly.size()];
          if ((y < std::min(p.y, q.y)) || (y > std::max(p.y, q.y)) || p.y == q.y) continue;
          const double x = p.x + (q.x - p.x) * (y - p.y) / (q.y - p.y);
          xl = std::min(xl, x);
          xr = std::max(xr, x);
        }
        if (xr <= xl) continue;
        const double ky =
            sigma == 0.0 ? 1.0 : phi_cdf((y - v + 0.5) / sigma) - phi_cdf((y - v - 0.5) / sigma);
        const double kx = kernel_integral(xr, u - 0.5, u + 0.5, sigma) -
                          kernel_integral(xl, u - 0.5, u + 0.5, sigma);
        total += 0.5 * h * gw[g] * ky * kx;
      }
    }
  }
  return total;
}

// The outline of the single feature at stage (0, 0), straight from the camera model.
std::vector<Vec2> feature_polygon(const CameraSimulator& sim, Vec2 stage_um) {
  const Vec2 c = sim.pattern().centre_um({0, 0}) - stage_um;
  const Vec2 h = sim.pattern().half_size_um();
  std::vector<Vec2> poly;
  for (Vec2 o : {Vec2{-h.x, -h.y}, Vec2{h.x, -h.y}, Vec2{h.x, h.y}, Vec2{-h.x, h.y}}) {
    poly.push_back(sim.camera().to_image(c + o));
  }
  return poly;
}

double max_polygon_error(CameraSimulator& sim, Vec2 stage_um, double sigma) {
  sim.render_optical(stage_um, {});
  const auto poly = feature_polygon(sim, stage_um);
  double worst = 0.0;
  for (int y = 0; y < sim.height(); ++y) {
    for (int x = 0; x < sim.width(); ++x) {
      worst = std::max(worst, std::abs(coverage_at(sim, x, y) - polygon_pixel(poly, x, y, sigma)));
    }
  }
  return worst;
}

TEST(CameraSimulator, AxisAlignedPixelsAreExactAreaIntegrals) {
  for (double sigma : {0.0, 0.5, 0.8, 1.5}) {
    auto sim = make(small_scene(sigma));
    Xoshiro256pp rng(20261214);
    for (int trial = 0; trial < 3; ++trial) {
      const Vec2 stage{rng.uniform(-3, 3), rng.uniform(-3, 3)};
      // Coverage is stored as float: 1e-6 is its resolution, not the method's.
      EXPECT_LT(max_polygon_error(sim, stage, sigma), 2e-6)
          << "sigma " << sigma << " stage " << stage.x << "," << stage.y;
    }
  }
}

TEST(CameraSimulator, RotatedPixelsMatchTheIndependentIntegral) {
  for (double rotation : {2.0, -5.0, 30.0}) {
    for (double sigma : {0.5, 0.8, 1.5}) {
      auto sim = make(small_scene(sigma, rotation));
      const double err = max_polygon_error(sim, {1.37, -0.81}, sigma);
      std::printf("rotation %5.1f deg, sigma %.1f px: max |coverage - reference| = %.2e\n",
                  rotation, sigma, err);
      EXPECT_LT(err, 2e-5) << "rotation " << rotation << " sigma " << sigma;
    }
  }
}

TEST(CameraSimulator, SharpRotatedEdgesMatchSupersampledArea) {
  auto sim = make(small_scene(0.0, 3.0));
  sim.render_optical({0.4, 0.2}, {});
  const auto poly = feature_polygon(sim, {0.4, 0.2});
  double worst = 0.0;
  for (int y = 0; y < sim.height(); ++y) {
    for (int x = 0; x < sim.width(); ++x) {
      worst = std::max(worst, std::abs(coverage_at(sim, x, y) - polygon_pixel(poly, x, y, 0.0)));
    }
  }
  // The renderer supersamples 24 × 24 for σ = 0: an edge pixel is off by at most ~1/48.
  EXPECT_LT(worst, 1.0 / 40.0);
}

TEST(CameraSimulator, MotionBlurIsTheTimeAverageOfStillFrames) {
  for (Vec2 velocity : {Vec2{20000, 0}, Vec2{0, -15000}, Vec2{30000, 12000}}) {
    for (double rotation : {0.0, 2.0}) {
      SceneConfig scene = small_scene(0.8, rotation);
      auto moving = make(scene);
      moving.render_optical({0.3, 0.1}, velocity);
      std::vector<double> average(moving.coverage().size(), 0.0);
      auto still = make(scene);
      constexpr int kSteps = 200;
      const Vec2 travel = scene.camera.exposure_s * velocity;
      for (int k = 0; k < kSteps; ++k) {
        const double s = (k + 0.5) / kSteps - 0.5;
        still.render_optical(Vec2{0.3, 0.1} + s * travel, {});
        for (std::size_t i = 0; i < average.size(); ++i) average[i] += still.coverage()[i] / kSteps;
      }
      double worst = 0.0;
      for (std::size_t i = 0; i < average.size(); ++i) {
        worst = std::max(worst, std::abs(average[i] - moving.coverage()[i]));
      }
      EXPECT_LT(worst, 5e-5) << "velocity " << velocity.x << "," << velocity.y << " rotation "
                             << rotation;
    }
  }
}

// Reference for distortion: the image-plane blur of the distorted feature,
// ∫∫ K(D(q)) |det J_D(q)| dq over the undistorted feature, by 2-D composite Gauss–Legendre.
double distorted_pixel(const CameraSimulator& sim, int u, int v, double sigma) {
  const auto& cam = sim.camera();
  const Vec2 c = cam.params().principal_point_px;
  const double k = cam.params().k1 / std::pow(cam.params().distortion_radius_px, 2);
  const auto poly = [&] {
    std::vector<Vec2> undistorted;
    for (Vec2 p : feature_polygon(sim, {})) undistorted.push_back(cam.undistort(p));
    return undistorted;
  }();
  // The undistorted feature is axis-aligned here (no rotation): integrate over its box.
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (Vec2 p : poly) {
    x0 = std::min(x0, p.x), x1 = std::max(x1, p.x), y0 = std::min(y0, p.y), y1 = std::max(y1, p.y);
  }
  const Vec2 qp = cam.undistort({static_cast<double>(u), static_cast<double>(v)});
  const double reach = 9.0 * sigma + 1.0;
  const double ax = std::max(x0, qp.x - reach), bx = std::min(x1, qp.x + reach);
  const double ay = std::max(y0, qp.y - reach), by = std::min(y1, qp.y + reach);
  if (ax >= bx || ay >= by) return 0.0;
  static const double gx[4] = {-0.8611363115940526, -0.3399810435848563, 0.3399810435848563,
                               0.8611363115940526};
  static const double gw[4] = {0.3478548451374538, 0.6521451548625461, 0.6521451548625461,
                               0.3478548451374538};
  const int nx = static_cast<int>(std::ceil((bx - ax) / 0.2));
  const int ny = static_cast<int>(std::ceil((by - ay) / 0.2));
  const double hx = (bx - ax) / nx, hy = (by - ay) / ny;
  double total = 0.0;
  for (int j = 0; j < ny; ++j) {
    for (int gj = 0; gj < 4; ++gj) {
      const double qy = ay + hy * (j + 0.5 + 0.5 * gx[gj]);
      for (int i = 0; i < nx; ++i) {
        for (int gi = 0; gi < 4; ++gi) {
          const double qx = ax + hx * (i + 0.5 + 0.5 * gx[gi]);
          const Vec2 r{qx - c.x, qy - c.y};
          const double s = 1.0 + k * dot(r, r);
          const Vec2 p = c + s * r;
          // det of J = s·I + 2k·r·rᵀ
          const double det = s * s + 2.0 * k * s * dot(r, r);
          const double kx = phi_cdf((p.x - u + 0.5) / sigma) - phi_cdf((p.x - u - 0.5) / sigma);
          const double ky = phi_cdf((p.y - v + 0.5) / sigma) - phi_cdf((p.y - v - 0.5) / sigma);
          total += 0.25 * hx * hy * gw[gi] * gw[gj] * kx * ky * det;
        }
      }
    }
  }
  return total;
}

TEST(CameraSimulator, DistortedPixelsMatchImagePlaneBlur) {
  // k1 0.02 about the image centre (the feature's corners move ~0.1 px), and an extreme 0.25
  // about a corner (the local magnification there reaches 1.8). The renderer blurs in the
  // undistorted frame with the PSF scaled by the local magnification normal to each edge: that
  // misses the PSF's skew from the distortion's curvature, an edge shift of order
  // 3·k1·r·σ²/R² (≈ 4e-4 px here, 1e-4 coverage), and within a blur radius of a corner the
  // cross term of the stretched PSF (≈ 1e-3 coverage).
  struct Case {
    double k1;
    double cx, cy;
    double edge_tolerance, corner_tolerance;
  };
  for (const Case& k : {Case{0.02, 35.5, 23.5, 2e-4, 1.5e-3}, Case{0.25, 6.0, 4.0, 2e-3, 1e-2}}) {
    SceneConfig scene = small_scene(0.8);
    scene.camera.k1 = k.k1;
    scene.camera.principal_point_x = k.cx;
    scene.camera.principal_point_y = k.cy;
    auto sim = make(scene);
    sim.render_optical({}, {});
    const auto corners = feature_polygon(sim, {});
    double edge_worst = 0.0;
    double corner_worst = 0.0;
    for (int y = 0; y < sim.height(); y += 1) {
      for (int x = 0; x < sim.width(); x += 3) {
        const double e = std::abs(coverage_at(sim, x, y) - distorted_pixel(sim, x, y, 0.8));
        double to_corner = 1e300;
        for (Vec2 c : corners)
          to_corner = std::min(to_corner, norm(c - Vec2{double(x), double(y)}));
        (to_corner > 5.0 * 0.8 + 1.0 ? edge_worst : corner_worst) =
            std::max(to_corner > 5.0 * 0.8 + 1.0 ? edge_worst : corner_worst, e);
      }
    }
    std::printf(
        "k1 %.2f: max |coverage - image-plane-blur reference| = %.2e along edges, %.2e near "
        "corners\n",
        k.k1, edge_worst, corner_worst);
    EXPECT_LT(edge_worst, k.edge_tolerance) << "k1 " << k.k1;
    EXPECT_LT(corner_worst, k.corner_tolerance) << "k1 " << k.k1;
  }
}

// Background-subtracted intensity centroid of the optical image in a window.
Vec2 centroid(const CameraSimulator& sim, int x0, int y0, int x1, int y1) {
  double s = 0, sx = 0, sy = 0;
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const double w = coverage_at(sim, x, y);
      s += w, sx += w * x, sy += w * y;
    }
  }
  return {sx / s, sy / s};
}

TEST(CameraSimulator, TruthAgreesWithIntensityCentroidOfBlurredFeature) {
  // Seeded sub-pixel positions; also with motion blur along x (a symmetric box in time).
  Xoshiro256pp rng(7);
  for (double rotation : {0.0, 1.5}) {
    for (double sigma : {0.8, 1.2}) {
      for (double velocity : {0.0, 20000.0}) {
        auto sim = make(small_scene(sigma, rotation));
        double worst = 0.0;
        for (int trial = 0; trial < 5; ++trial) {
          const Vec2 stage{rng.uniform(-10, 10), rng.uniform(-10, 10)};
          sim.render_optical(stage, {velocity, 0.0});
          ASSERT_EQ(sim.truth().size(), 1U);
          const Vec2 truth = sim.truth()[0].centre_px;
          const Vec2 got = centroid(sim, 0, 0, sim.width() - 1, sim.height() - 1);
          worst = std::max({worst, std::abs(got.x - truth.x), std::abs(got.y - truth.y)});
        }
        std::printf(
            "rotation %.1f deg, sigma %.1f px, velocity %5.0f um/s: max |centroid - truth| = %.1e "
            "px\n",
            rotation, sigma, velocity, worst);
        EXPECT_LT(worst, 0.002) << "rotation " << rotation << " sigma " << sigma << " velocity "
                                << velocity;
      }
    }
  }
}

TEST(CameraSimulator, DefaultSceneShowsSixteenCompleteFeatures) {
  auto sim = make(SceneConfig{});
  sim.render_optical({}, {});
  ASSERT_EQ(sim.truth().size(), 16U);
  // Two rows of eight, symmetric about the image centre (309, 37) at stage (0, 0).
  EXPECT_NEAR(sim.truth()[0].centre_px.x, 309.0 - 840.0 / 3.08, 1e-9);
  EXPECT_NEAR(sim.truth()[0].centre_px.y, 37.0 - 57.5 / 3.08, 1e-9);
  EXPECT_NEAR(sim.truth()[15].centre_px.x, 309.0 + 840.0 / 3.08, 1e-9);
  EXPECT_NEAR(sim.truth()[15].centre_px.y, 37.0 + 57.5 / 3.08, 1e-9);
}

TEST(CameraSimulator, FeaturesCrossingTheBorderAreNotComplete) {
  auto sim = make(SceneConfig{});
  sim.render_optical({60.0, 0.0}, {});  // the left column slides out of the image
  for (const auto& t : sim.truth()) {
    const double half_w = 110.0 / 3.08;
    EXPECT_GE(t.centre_px.x - half_w, -0.5);
    EXPECT_LE(t.centre_px.x + half_w, 618.5);
  }
  EXPECT_EQ(sim.truth().size(), 14U);
}

TEST(CameraSimulator, StageMovingPlusXMovesFeaturesMinusX) {
  auto sim = make(SceneConfig{});
  sim.render_optical({0.0, 0.0}, {});
  const Vec2 before = sim.truth()[3].centre_px;
  const LatticeIndex index = sim.truth()[3].index;
  sim.render_optical({30.8, -3.08}, {});
  for (const auto& t : sim.truth()) {
    if (t.index == index) {
      EXPECT_NEAR(t.centre_px.x, before.x - 10.0, 1e-9);
      EXPECT_NEAR(t.centre_px.y, before.y + 1.0, 1e-9);
      return;
    }
  }
  FAIL() << "feature no longer in view";
}

TEST(CameraSimulator, RotationFollowsTheCameraConvention) {
  SceneConfig scene;
  scene.camera.rotation_deg = 2.0;
  auto sim = make(scene);
  sim.render_optical({}, {});
  // Along a row (same j), the centres advance at 2° in image coordinates (y down).
  const auto t = sim.truth();
  ASSERT_GE(t.size(), 2U);
  ASSERT_EQ(t[0].index.j, t[1].index.j);
  const Vec2 d = t[1].centre_px - t[0].centre_px;
  EXPECT_NEAR(std::atan2(d.y, d.x) * 180.0 / std::numbers::pi, 2.0, 1e-9);
}

TEST(CameraSimulator, MissingFeaturesAreAbsentFromImageAndTruth) {
  SceneConfig scene;
  scene.pattern.missing_fraction = 0.3;
  scene.sensor.read_noise_grey = 0.0;
  auto sim = make(scene);
  sim.render_optical({}, {});
  EXPECT_LT(sim.truth().size(), 16U);
  EXPECT_GT(sim.truth().size(), 3U);
  // Every lattice site of the full view is either in the truth or dark at its centre.
  auto full = make(SceneConfig{});
  full.render_optical({}, {});
  for (const auto& f : full.truth()) {
    const bool present = sim.pattern().present(f.index);
    const auto x = static_cast<int>(std::lround(f.centre_px.x));
    const auto y = static_cast<int>(std::lround(f.centre_px.y));
    EXPECT_NEAR(coverage_at(sim, x, y), present ? 1.0 : 0.0, 1e-6);
  }
}

TEST(CameraSimulator, PlacementJitterIsAPropertyOfTheProduct) {
  SceneConfig scene;
  scene.pattern.placement_jitter_um = 1.0;
  auto sim = make(scene);
  sim.render_optical({}, {});
  const FeatureTruth a = sim.truth()[5];
  sim.render_optical({240.0, 0.0}, {});  // one pitch on: the same feature, one pitch to the left
  bool found = false;
  for (const auto& t : sim.truth()) {
    if (t.index == a.index) {
      EXPECT_NEAR(t.centre_px.x, a.centre_px.x - 240.0 / 3.08, 1e-9);
      EXPECT_NEAR(t.centre_px.y, a.centre_px.y, 1e-9);
      found = true;
    }
  }
  EXPECT_TRUE(found);
  const Vec2 nominal = sim.pattern().nominal_centre_um(a.index);
  const Vec2 actual = sim.pattern().centre_um(a.index);
  EXPECT_GT(norm(actual - nominal), 0.0);
}

TEST(CameraSimulator, NoiseHasTheConfiguredSigmaAndIsSeededPerFrame) {
  SceneConfig scene;
  scene.sensor.read_noise_grey = 4.0;
  auto sim = make(scene);
  Image a(sim.width(), sim.height()), b(sim.width(), sim.height()), c(sim.width(), sim.height());
  ASSERT_EQ(sim.render({}, {}, 1, a.view()), RenderStatus::ok);
  ASSERT_EQ(sim.render({}, {}, 1, b.view()), RenderStatus::ok);
  ASSERT_EQ(sim.render({}, {}, 2, c.view()), RenderStatus::ok);
  EXPECT_TRUE(std::equal(a.pixels().begin(), a.pixels().end(), b.pixels().begin()));
  EXPECT_FALSE(std::equal(a.pixels().begin(), a.pixels().end(), c.pixels().begin()));
  double sum = 0, sum2 = 0;
  std::size_t n = 0;
  for (int y = 0; y < sim.height(); ++y) {
    for (int x = 0; x < sim.width(); ++x) {
      const double r = a.view()(x, y) - sim.expected_grey(x, y);
      sum += r, sum2 += r * r, ++n;
    }
  }
  const double mean = sum / static_cast<double>(n);
  const double sd = std::sqrt(sum2 / static_cast<double>(n) - mean * mean);
  // Quantisation adds 1/12 grey² of variance.
  EXPECT_NEAR(sd, std::sqrt(16.0 + 1.0 / 12.0), 0.1);
  EXPECT_NEAR(mean, 0.0, 0.06);
}

TEST(CameraSimulator, ShotNoiseGrowsWithTheSignal) {
  SceneConfig scene;
  scene.sensor.read_noise_grey = 0.0;
  scene.sensor.electrons_per_grey = 0.5;  // variance = grey / 0.5
  auto sim = make(scene);
  Image img(sim.width(), sim.height());
  sim.render({}, {}, 3, img.view());
  double bright2 = 0, dark2 = 0;
  int nb = 0, nd = 0;
  for (int y = 0; y < sim.height(); ++y) {
    for (int x = 0; x < sim.width(); ++x) {
      const double e = sim.expected_grey(x, y);
      const double r = img.view()(x, y) - e;
      if (std::abs(e - 200.0) < 1e-6) bright2 += r * r, ++nb;
      if (std::abs(e - 40.0) < 1e-6) dark2 += r * r, ++nd;
    }
  }
  EXPECT_NEAR(std::sqrt(bright2 / nb), std::sqrt(400.0), 0.6);
  EXPECT_NEAR(std::sqrt(dark2 / nd), std::sqrt(80.0), 0.4);
}

TEST(CameraSimulator, VignettingDarkensTheCorners) {
  SceneConfig scene;
  scene.optics.vignetting = 0.3;
  auto sim = make(scene);
  sim.render_optical({}, {});
  EXPECT_NEAR(sim.expected_grey(309, 37), 40.0 + 160.0 * coverage_at(sim, 309, 37), 1e-4);
  const double r2 = 309.0 * 309.0 + 37.0 * 37.0;
  const double R2 = 0.25 * (619.0 * 619.0 + 75.0 * 75.0);
  EXPECT_NEAR(sim.expected_grey(0, 0), 40.0 * (1.0 - 0.3 * r2 / R2), 1e-4);
}

TEST(CameraSimulator, DarkFeaturesOnBrightSubstrate) {
  SceneConfig scene;
  scene.pattern.background_grey = 200.0;
  scene.pattern.feature_grey = 40.0;
  auto sim = make(scene);
  sim.render_optical({}, {});
  const Vec2 c = sim.truth()[0].centre_px;
  EXPECT_NEAR(
      sim.expected_grey(static_cast<int>(std::lround(c.x)), static_cast<int>(std::lround(c.y))),
      40.0, 1e-4);
  EXPECT_NEAR(sim.expected_grey(0, 0), 200.0, 1e-4);
}

TEST(CameraSimulator, RenderAllocatesNothing) {
  SceneConfig scene;
  scene.camera.rotation_deg = 1.0;
  for (const SceneConfig& s : {SceneConfig{}, scene}) {
    auto sim = make(s);
    Image img(sim.width(), sim.height());
    sim.render({0, 0}, {20000, 0}, 0, img.view());  // first frame: warms any lazy statics
    kiloservo::testing::AllocationCounter counter;
    for (int k = 1; k < 5; ++k) {
      sim.render({20.0 * k, 3.0 * k}, {20000, 5000}, static_cast<std::uint64_t>(k), img.view());
    }
    EXPECT_EQ(counter.count(), 0U);
  }
}

TEST(CameraSimulator, RejectsAWrongOutputSize) {
  auto sim = make(SceneConfig{});
  Image img(10, 10);
  EXPECT_EQ(sim.render({}, {}, 0, img.view()), RenderStatus::wrong_output_size);
}

TEST(CameraSimulator, RendersIntoAStridedView) {
  auto sim = make(SceneConfig{});
  Image plain(sim.width(), sim.height());
  sim.render({}, {}, 4, plain.view());
  std::vector<std::uint8_t> buffer(static_cast<std::size_t>((sim.width() + 13) * sim.height()), 7);
  GrayView strided(buffer.data(), sim.width(), sim.height(), sim.width() + 13);
  sim.render({}, {}, 4, strided);
  for (int y = 0; y < sim.height(); ++y) {
    for (int x = 0; x < sim.width(); ++x) ASSERT_EQ(strided(x, y), plain.view()(x, y));
    for (int x = sim.width(); x < sim.width() + 13; ++x)
      ASSERT_EQ(buffer[static_cast<std::size_t>(y * (sim.width() + 13) + x)], 7);
  }
}

TEST(CameraSimulator, InvalidSceneIsRejectedWithEveryReason) {
  SceneConfig scene;
  scene.pattern.feature_width_um = 300.0;  // wider than the 240 µm pitch
  scene.pattern.feature_grey = 40.0;       // no contrast
  auto sim = CameraSimulator::create(scene);
  ASSERT_FALSE(sim.has_value());
  EXPECT_EQ(sim.error().messages().size(), 2U);
  EXPECT_NE(sim.error().what().find(
                "pattern.feature_width_um = 300.0: must be less than pattern.pitch_x_um"),
            std::string::npos);
}

}  // namespace
}  // namespace kiloservo::sim
