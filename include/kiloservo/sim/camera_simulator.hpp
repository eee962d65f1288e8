// SPDX-License-Identifier: MIT
// CameraSimulator: renders the product pattern as the camera sees it at a stage position, with
// the exact centres of all complete features — the yardstick of every accuracy figure.
//
// Model, in order: the product (ProductPattern) seen through the telecentric camera model
// (scale, rotation, skew, radial distortion), blurred by a Gaussian PSF (σ px), moving during
// the exposure (the stage's velocity times the exposure time), integrated over each pixel's
// area, shaded by vignetting, with read and shot noise, quantised to 8 bits.
//
// Pixel values are exact area integrals. For an axis-aligned lattice without distortion every
// feature is separable: each pixel is the product of two closed-form 1-D profiles (see
// detail/edge_profile.hpp), with motion along one axis also in closed form and diagonal motion
// by Gauss–Legendre quadrature over the exposure. With rotation or skew but no distortion, a
// pixel within reach of one pair of parallel edges only is closed form too (the pixel square
// projects onto the edge normal as a trapezoid: edge_profile.hpp's half_plane_pixel, per node of
// the exposure). Pixels near a corner, and with distortion every pixel near an edge, are
// integrated by tensor Gauss–Legendre quadrature (midpoint supersampling when σ < 0.4 px) of
// the blurred pattern; pixels far from every edge are exact by classification.
// The blurred pattern there is the product of the two edge-normal step profiles: exact for a
// rectangle; with skew, exact along the edges and approximate within a blur radius of the
// corners (edge-based centre estimates never use those pixels). With distortion the blur is
// applied in the undistorted frame with the PSF scaled by the local magnification normal to
// each edge; what that misses is the PSF's skew from the distortion's curvature, an edge shift
// of order 3·k1·r·σ²/R² (≈ 4e-4 px at k1 = 0.02; tests/sim measures it), and the cross term
// near the corners. Noise: Gaussian read noise, and shot noise as a Gaussian of variance
// signal/gain, then rounding to 8 bits. Pixels of the substrate or a feature's interior (coverage
// 0 or 1, no vignetting) draw their grey level from its exact discrete law (LevelSampler); the
// others take a deviate from NormalSampler::from_bits (4096 equal-probability bins, exact tails).
//
// Truth: a feature is complete when its outline over the whole exposure lies inside the image
// ([-½, W - ½] × [-½, H - ½] in DESIGN.md's pixel convention); its centre is the image of the
// feature's true centre at mid-exposure (the frame's time stamp), through the camera model.
//
// Real-time contract: create() validates and allocates everything; render(), render_optical()
// and digitise() are noexcept, allocate nothing and take time bounded by the view's size.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "kiloservo/calib/telecentric_camera.hpp"
#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/image.hpp"
#include "kiloservo/sim/detail/gauss_legendre.hpp"
#include "kiloservo/sim/detail/level_sampler.hpp"
#include "kiloservo/sim/detail/profile_cache.hpp"
#include "kiloservo/sim/product_pattern.hpp"
#include "kiloservo/sim/scene_config.hpp"

namespace kiloservo::sim {

struct FeatureTruth {
  LatticeIndex index;
  Vec2 centre_px;
};

enum class RenderStatus {
  ok,
  wrong_output_size,  // the output view is not width × height
};

class CameraSimulator {
 public:
  static Expected<CameraSimulator> create(const SceneConfig& scene);

  [[nodiscard]] int width() const noexcept { return scene_.camera.width_px; }
  [[nodiscard]] int height() const noexcept { return scene_.camera.height_px; }
  [[nodiscard]] const SceneConfig& scene() const noexcept { return scene_; }
  [[nodiscard]] const calib::TelecentricCamera& camera() const noexcept { return camera_; }
  [[nodiscard]] const ProductPattern& pattern() const noexcept { return pattern_; }

  // The frame at stage position `stage_um` (mid-exposure) moving at `velocity_um_s`, with the
  // noise of stream `frame_index`: render_optical() followed by digitise().
  RenderStatus render(Vec2 stage_um, Vec2 velocity_um_s, std::uint64_t frame_index,
                      GrayView out) noexcept;

  // The noise-free optical image (before vignetting, noise and quantisation) and the truth.
  void render_optical(Vec2 stage_um, Vec2 velocity_um_s) noexcept;
  // Shading, noise of stream `frame_index`, and quantisation of the last optical image.
  RenderStatus digitise(std::uint64_t frame_index, GrayView out) noexcept;

  // Feature coverage of each pixel of the last optical image, row-major, in [0, 1].
  [[nodiscard]] std::span<const float> coverage() const noexcept { return coverage_; }
  // Expected grey level of pixel (x, y) of the last optical image: shading without noise.
  [[nodiscard]] double expected_grey(int x, int y) const noexcept;
  // The complete features of the last optical image, in row-major lattice order.
  [[nodiscard]] std::span<const FeatureTruth> truth() const noexcept {
    return {truth_.data(), truth_count_};
  }

 private:
  CameraSimulator(const SceneConfig& scene, const calib::TelecentricCamera& camera);
  void add_separable_feature(Vec2 centre_px, Vec2 motion_px) noexcept;
  void add_general_feature(Vec2 centre_um, Vec2 stage_um, Vec2 motion_um) noexcept;
  bool complete(Vec2 centre_um, Vec2 stage_um, Vec2 motion_um) const noexcept;

  SceneConfig scene_;
  calib::TelecentricCamera camera_;
  ProductPattern pattern_;
  bool separable_ = true;  // axis-aligned lattice, no distortion: closed form per pixel
  Vec2 view_min_um_;       // product-space box that can touch the image, relative to the stage
  Vec2 view_max_um_;
  std::vector<float> coverage_;            // W × H
  std::vector<float> shading_;             // W × H vignetting factors (empty when there is none)
  detail::ProfileCache profiles_x_{1, 0};  // separable path: the frame's column profiles
  detail::ProfileCache profiles_y_{1, 0};  // and its row profiles
  std::vector<std::uint32_t> bits_;        // one row of random words, one per pixel
  detail::LevelSampler background_level_;  // the substrate's grey level, noise included
  detail::LevelSampler feature_level_;     // a feature interior's
  std::vector<FeatureTruth> truth_;
  std::size_t truth_count_ = 0;
  detail::QuadratureRule pixel_rule_;               // over a pixel's side, for the general path
  std::vector<detail::QuadratureRule> time_rules_;  // [n]: n-point rule over the exposure
  [[nodiscard]] const detail::QuadratureRule& time_rule(double travel_px) const noexcept;
};

}  // namespace kiloservo::sim
