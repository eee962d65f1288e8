// SPDX-License-Identifier: MIT
#include "kiloservo/sim/camera_simulator.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "kiloservo/core/random.hpp"
#include "kiloservo/sim/detail/digitise_row.hpp"
#include "kiloservo/sim/detail/edge_profile.hpp"

namespace kiloservo::sim {
namespace {

using detail::kTailSigmas;

// Motion below this (px over the exposure) is no motion.
constexpr double kStillPx = 1e-9;
// The most Gauss–Legendre nodes over one exposure.
constexpr int kMaxTimeNodes = 32;

// The 8 outline points of a feature (corners and edge midpoints), relative to its centre.
std::array<Vec2, 8> outline(Vec2 half) {
  return {Vec2{-half.x, -half.y}, Vec2{0, -half.y}, Vec2{half.x, -half.y}, Vec2{half.x, 0},
          Vec2{half.x, half.y},   Vec2{0, half.y},  Vec2{-half.x, half.y}, Vec2{-half.x, 0}};
}

int floor_int(double v) { return static_cast<int>(std::floor(v)); }

// row[i] += w·profile[i]: a feature's separable coverage into one image row (a profile never
// overlaps the image).
void add_scaled(float* __restrict row, const float* __restrict profile, float w, int n) noexcept {
  for (int i = 0; i < n; ++i) row[i] += w * profile[i];
}
int ceil_int(double v) { return static_cast<int>(std::ceil(v)); }

}  // namespace

Expected<CameraSimulator> CameraSimulator::create(const SceneConfig& scene) {
  Error errors = validate(scene);
  if (!errors.empty()) return errors;
  auto camera = calib::TelecentricCamera::create(camera_params(scene.camera));
  if (!camera) return camera.error();
  return CameraSimulator(scene, *camera);
}

CameraSimulator::CameraSimulator(const SceneConfig& scene, const calib::TelecentricCamera& camera)
    : scene_(scene), camera_(camera), pattern_(scene.pattern) {
  const int w = scene.camera.width_px;
  const int h = scene.camera.height_px;
  const auto pixels = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  const auto& cam = scene.camera;
  separable_ = cam.rotation_deg == 0.0 && cam.skew_deg == 0.0 && cam.k1 == 0.0;
  coverage_.assign(pixels, 0.0F);
  bits_.assign(static_cast<std::size_t>(w), 0U);
  // The levels of uniform pixels, with the general path's noise: read noise and shot noise.
  const auto level = [&scene](double grey) {
    const double shot = scene.sensor.electrons_per_grey > 0.0
                            ? std::max(grey, 0.0) / scene.sensor.electrons_per_grey
                            : 0.0;
    const double read = scene.sensor.read_noise_grey;
    return detail::LevelSampler(grey, std::sqrt(read * read + shot));
  };
  background_level_ = level(scene.pattern.background_grey);
  feature_level_ = level(scene.pattern.feature_grey);

  // The product-space box (relative to the stage) that the image border encloses.
  view_min_um_ = {std::numeric_limits<double>::max(), std::numeric_limits<double>::max()};
  view_max_um_ = -view_min_um_;
  constexpr int kBorderSamples = 64;
  for (int k = 0; k <= kBorderSamples; ++k) {
    const double f = static_cast<double>(k) / kBorderSamples;
    const double x = -0.5 + f * w;
    const double y = -0.5 + f * h;
    for (Vec2 p : {Vec2{x, -0.5}, Vec2{x, h - 0.5}, Vec2{-0.5, y}, Vec2{w - 0.5, y}}) {
      const Vec2 d = camera_.to_product(p);
      view_min_um_ = {std::min(view_min_um_.x, d.x), std::min(view_min_um_.y, d.y)};
      view_max_um_ = {std::max(view_max_um_.x, d.x), std::max(view_max_um_.y, d.y)};
    }
  }
  // Complete features lie inside that box: that bounds how many there can be.
  const auto& p = scene.pattern;
  const double nx = std::floor((view_max_um_.x - view_min_um_.x) / p.pitch_x_um) + 2.0;
  const double ny = std::floor((view_max_um_.y - view_min_um_.y) / p.pitch_y_um) + 2.0;
  truth_.resize(static_cast<std::size_t>(nx * ny));
  // A frame's profiles: one per column and row of features that can touch the image (twice
  // over, for jittered patterns; diagonal motion's per-node profiles mostly miss).
  profiles_x_ =
      detail::ProfileCache(2 * static_cast<std::size_t>(nx + 3.0), static_cast<std::size_t>(w));
  profiles_y_ =
      detail::ProfileCache(2 * static_cast<std::size_t>(ny + 3.0), static_cast<std::size_t>(h));

  if (scene.optics.vignetting > 0.0) {
    shading_.resize(pixels);
    const Vec2 c = camera_.params().principal_point_px;
    const double r2 = std::pow(calib::TelecentricCamera::diagonal_radius_px(w, h), 2);
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const Vec2 d = Vec2{static_cast<double>(x), static_cast<double>(y)} - c;
        shading_[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) +
                 static_cast<std::size_t>(x)] =
            static_cast<float>(1.0 - scene.optics.vignetting * dot(d, d) / r2);
      }
    }
  }
  const double sigma = scene.optics.blur_sigma_px;
  pixel_rule_ = sigma >= 0.4 ? detail::gauss_legendre(std::clamp(ceil_int(4.0 / sigma), 5, 12))
                             : detail::midpoint_rule(24);
  time_rules_.resize(kMaxTimeNodes + 1);
  for (int n = 1; n <= kMaxTimeNodes; ++n)
    time_rules_[static_cast<std::size_t>(n)] = detail::gauss_legendre(n);
}

const detail::QuadratureRule& CameraSimulator::time_rule(double travel_px) const noexcept {
  // The blurred image changes on the scale of σ (at least a quarter pixel for sharp edges): a
  // few nodes per σ of travel integrate the exposure to well below the float resolution.
  const double scale = std::max(scene_.optics.blur_sigma_px, 0.25);
  const int n = std::clamp(ceil_int(3.0 * travel_px / scale) + 2, 2, kMaxTimeNodes);
  return time_rules_[static_cast<std::size_t>(n)];
}

RenderStatus CameraSimulator::render(Vec2 stage_um, Vec2 velocity_um_s, std::uint64_t frame_index,
                                     GrayView out) noexcept {
  if (out.width() != width() || out.height() != height()) return RenderStatus::wrong_output_size;
  render_optical(stage_um, velocity_um_s);
  return digitise(frame_index, out);
}

void CameraSimulator::render_optical(Vec2 stage_um, Vec2 velocity_um_s) noexcept {
  std::fill(coverage_.begin(), coverage_.end(), 0.0F);
  profiles_x_.clear();
  profiles_y_.clear();
  truth_count_ = 0;
  const auto& p = scene_.pattern;
  const Vec2 motion_um = scene_.camera.exposure_s * velocity_um_s;
  const Vec2 half = pattern_.half_size_um();
  const double um_per_px = std::max(scene_.camera.um_per_px_x, scene_.camera.um_per_px_y) * 1.2;
  const double margin_um = (kTailSigmas * scene_.optics.blur_sigma_px + 2.0) * um_per_px +
                           0.5 * norm(motion_um) + 4.0 * p.placement_jitter_um;
  // Lattice indices whose features can touch the image.
  const Vec2 lo = stage_um + view_min_um_ - half - Vec2{margin_um, margin_um};
  const Vec2 hi = stage_um + view_max_um_ + half + Vec2{margin_um, margin_um};
  const auto i0 = static_cast<std::int64_t>(std::floor((lo.x - p.offset_x_um) / p.pitch_x_um));
  const auto i1 = static_cast<std::int64_t>(std::ceil((hi.x - p.offset_x_um) / p.pitch_x_um));
  const auto j0 = static_cast<std::int64_t>(std::floor((lo.y - p.offset_y_um) / p.pitch_y_um));
  const auto j1 = static_cast<std::int64_t>(std::ceil((hi.y - p.offset_y_um) / p.pitch_y_um));
  const calib::Mat2& a = camera_.product_to_image();
  const Vec2 c = camera_.params().principal_point_px;
  for (std::int64_t j = j0; j <= j1; ++j) {
    for (std::int64_t i = i0; i <= i1; ++i) {
      const LatticeIndex k{i, j};
      if (!pattern_.present(k)) continue;
      const Vec2 centre_um = pattern_.centre_um(k);
      if (separable_) {
        add_separable_feature(c + a * (centre_um - stage_um), -(a * motion_um));
      } else {
        add_general_feature(centre_um, stage_um, motion_um);
      }
      if (complete(centre_um, stage_um, motion_um) && truth_count_ < truth_.size()) {
        truth_[truth_count_++] = {k, camera_.to_image(centre_um - stage_um)};
      }
    }
  }
}

void CameraSimulator::add_separable_feature(Vec2 centre_px, Vec2 motion_px) noexcept {
  const int w = width();
  const int h = height();
  const double sigma = scene_.optics.blur_sigma_px;
  const Vec2 half{pattern_.half_size_um().x / scene_.camera.um_per_px_x,
                  pattern_.half_size_um().y / scene_.camera.um_per_px_y};
  const double reach = kTailSigmas * sigma + 1.0;
  const int x0 = std::max(0, floor_int(centre_px.x - half.x - reach - 0.5 * std::abs(motion_px.x)));
  const int x1 =
      std::min(w - 1, ceil_int(centre_px.x + half.x + reach + 0.5 * std::abs(motion_px.x)));
  const int y0 = std::max(0, floor_int(centre_px.y - half.y - reach - 0.5 * std::abs(motion_px.y)));
  const int y1 =
      std::min(h - 1, ceil_int(centre_px.y + half.y + reach + 0.5 * std::abs(motion_px.y)));
  if (x0 > x1 || y0 > y1) return;

  // 1-D coverage of [centre - half, centre + half] along one axis, moving by `m` over the
  // exposure: from the frame's cache, computed on a miss.
  auto profile = [sigma](detail::ProfileCache& cache, int from, int to, double centre, double hw,
                         double m) {
    const detail::ProfileCache::Slot slot = cache.find({centre, hw, m, from, to});
    if (slot.fresh) detail::interval_profile(slot.values, from, to, centre, hw, m, sigma);
    return static_cast<const float*>(slot.values);
  };
  auto accumulate = [&](const float* px, const float* py, double weight) {
    for (int y = y0; y <= y1; ++y) {
      const auto wy = static_cast<float>(weight * py[y]);
      if (wy == 0.0F) continue;
      add_scaled(coverage_.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + x0,
                 px + x0, wy, x1 - x0 + 1);
    }
  };
  if (std::abs(motion_px.x) < kStillPx || std::abs(motion_px.y) < kStillPx) {
    // Still, or moving along one axis: both profiles in closed form.
    accumulate(profile(profiles_x_, x0, x1, centre_px.x, half.x, motion_px.x),
               profile(profiles_y_, y0, y1, centre_px.y, half.y, motion_px.y), 1.0);
    return;
  }
  // Diagonal motion: the exposure by Gauss–Legendre quadrature, each node in closed form.
  const detail::QuadratureRule& rule = time_rule(norm(motion_px));
  for (std::size_t n = 0; n < rule.nodes.size(); ++n) {
    const Vec2 at = centre_px + rule.nodes[n] * motion_px;
    accumulate(profile(profiles_x_, x0, x1, at.x, half.x, 0.0),
               profile(profiles_y_, y0, y1, at.y, half.y, 0.0), rule.weights[n]);
  }
}

void CameraSimulator::add_general_feature(Vec2 centre_um, Vec2 stage_um, Vec2 motion_um) noexcept {
  const int w = width();
  const int h = height();
  const double sigma = scene_.optics.blur_sigma_px;
  const Vec2 half = pattern_.half_size_um();
  const Vec2 rel_um = centre_um - stage_um;  // feature centre relative to the stage, mid-exposure
  // The feature's image bounding box over the exposure.
  double bx0 = std::numeric_limits<double>::max();
  double by0 = bx0;
  double bx1 = -bx0;
  double by1 = -bx0;
  for (double s : {-0.5, 0.5}) {
    for (Vec2 o : outline(half)) {
      const Vec2 u = camera_.to_image(rel_um - s * motion_um + o);
      bx0 = std::min(bx0, u.x);
      bx1 = std::max(bx1, u.x);
      by0 = std::min(by0, u.y);
      by1 = std::max(by1, u.y);
    }
  }
  const double reach = kTailSigmas * sigma + 1.5;
  const int x0 = std::max(0, floor_int(bx0 - reach));
  const int x1 = std::min(w - 1, ceil_int(bx1 + reach));
  const int y0 = std::max(0, floor_int(by0 - reach));
  const int y1 = std::min(h - 1, ceil_int(by1 + reach));
  if (x0 > x1 || y0 > y1) return;

  const calib::Mat2& a_inv = camera_.image_to_product();
  const Vec2 c = camera_.params().principal_point_px;
  // µm of product coordinate per px of image distance normal to the x and y edges.
  const double gx = std::hypot(a_inv.a, a_inv.b);
  const double gy = std::hypot(a_inv.c, a_inv.d);
  const Vec2 motion_px{norm(motion_um) / gx, norm(motion_um) / gy};
  const bool moving = norm(motion_um) / std::max(gx, gy) >= kStillPx;
  const detail::QuadratureRule& rule = time_rule(norm(motion_um) / std::min(gx, gy));
  const double settle =
      0.72 + kTailSigmas * sigma + 0.5 * std::max(motion_px.x, motion_px.y) + 0.05;
  // The blur is the image plane's; distortion stretches it by the local magnification normal
  // to each edge, |det J| / |J·tangent|, J the Jacobian of the distortion at the pixel.
  const calib::Mat2& a = camera_.product_to_image();
  const Vec2 tangent_x =
      (1.0 / std::hypot(a.b, a.d)) * Vec2{a.b, a.d};  // x edges run along product y
  const Vec2 tangent_y = (1.0 / std::hypot(a.a, a.c)) * Vec2{a.a, a.c};
  const double k = camera_.params().k1 / std::pow(camera_.params().distortion_radius_px, 2);
  double sx = gx * sigma;
  double sy = gy * sigma;
  // Blurred indicator in feature-local product coordinates l (µm).
  auto blurred = [&](Vec2 l) {
    if (sigma <= 0.0) return (std::abs(l.x) < half.x && std::abs(l.y) < half.y) ? 1.0 : 0.0;
    // Φ beyond the tail is 0 or 1 to 4e-11 (at a corner, two of the four edges are that far).
    const auto cdf = [](double t) {
      return t >= kTailSigmas ? 1.0 : (t <= -kTailSigmas ? 0.0 : detail::normal_cdf(t));
    };
    const double fx = cdf((half.x - l.x) / sx) + cdf((half.x + l.x) / sx) - 1.0;
    const double fy = cdf((half.y - l.y) / sy) + cdf((half.y + l.y) / sy) - 1.0;
    return fx * fy;
  };
  // Each pair of edges in the image: µm of product coordinate per px along its normal, the
  // normal's direction cosines in pixel axes, and the travel along it over the exposure (px).
  struct Edges {
    double g, c, s, travel_px;
  };
  const Edges x_pair{gx, std::abs(a_inv.a) / gx, std::abs(a_inv.b) / gx, motion_um.x / gx};
  const Edges y_pair{gy, std::abs(a_inv.c) / gy, std::abs(a_inv.d) / gy, motion_um.y / gy};
  const auto& nodes = pixel_rule_.nodes;
  const auto& weights = pixel_rule_.weights;
  for (int y = y0; y <= y1; ++y) {
    float* row = coverage_.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(w);
    for (int x = x0; x <= x1; ++x) {
      const Vec2 p{static_cast<double>(x), static_cast<double>(y)};
      const Vec2 q = camera_.undistort(p);
      const Vec2 l = a_inv * (q - c) - rel_um;
      const double ex = (half.x - std::abs(l.x)) / gx;  // px inside the x edges (negative: outside)
      const double ey = (half.y - std::abs(l.y)) / gy;
      if (ex < -settle || ey < -settle) continue;
      if (ex > settle && ey > settle) {
        row[x] += 1.0F;
        continue;
      }
      if (k == 0.0 && (ex > settle || ey > settle)) {
        // Away from the corners only one pair of parallel edges is within reach: without
        // distortion they are straight, and each blurred half-plane's pixel integral is closed
        // form (half_plane_pixel), at each node of the exposure.
        const bool x_edges = ey > settle;
        const Edges& e = x_edges ? x_pair : y_pair;
        const double along = x_edges ? l.x : l.y;
        const double half_size = x_edges ? half.x : half.y;
        double value = 0.0;
        const std::size_t times = moving ? rule.nodes.size() : 1;
        for (std::size_t t = 0; t < times; ++t) {
          const double shift = moving ? rule.nodes[t] * e.travel_px : 0.0;
          const double at = along / e.g + shift;  // px from the centre line, at this node
          const double inside = detail::half_plane_pixel(half_size / e.g - at, e.c, e.s, sigma) +
                                detail::half_plane_pixel(half_size / e.g + at, e.c, e.s, sigma) -
                                1.0;
          value += (moving ? rule.weights[t] : 1.0) * inside;
        }
        row[x] += static_cast<float>(value);
        continue;
      }
      if (k != 0.0) {
        const Vec2 r = q - c;
        const double stretch = 1.0 + k * dot(r, r);
        const double det = stretch * (stretch + 2.0 * k * dot(r, r));
        sx = gx * sigma * norm(stretch * tangent_x + 2.0 * k * dot(r, tangent_x) * r) / det;
        sy = gy * sigma * norm(stretch * tangent_y + 2.0 * k * dot(r, tangent_y) * r) / det;
      }
      double sum = 0.0;
      for (std::size_t iy = 0; iy < nodes.size(); ++iy) {
        for (std::size_t ix = 0; ix < nodes.size(); ++ix) {
          const Vec2 lq = a_inv * (camera_.undistort(p + Vec2{nodes[ix], nodes[iy]}) - c) - rel_um;
          double value = 0.0;
          if (moving) {
            for (std::size_t t = 0; t < rule.nodes.size(); ++t) {
              value += rule.weights[t] * blurred(lq + rule.nodes[t] * motion_um);
            }
          } else {
            value = blurred(lq);
          }
          sum += weights[ix] * weights[iy] * value;
        }
      }
      row[x] += static_cast<float>(sum);
    }
  }
}

bool CameraSimulator::complete(Vec2 centre_um, Vec2 stage_um, Vec2 motion_um) const noexcept {
  const double xmax = width() - 0.5;
  const double ymax = height() - 0.5;
  for (double s : {-0.5, 0.5}) {
    for (Vec2 o : outline(pattern_.half_size_um())) {
      const Vec2 u = camera_.to_image(centre_um - stage_um - s * motion_um + o);
      if (!(u.x >= -0.5 && u.x <= xmax && u.y >= -0.5 && u.y <= ymax)) return false;
    }
  }
  return true;
}

double CameraSimulator::expected_grey(int x, int y) const noexcept {
  const auto index =
      static_cast<std::size_t>(y) * static_cast<std::size_t>(width()) + static_cast<std::size_t>(x);
  const auto& p = scene_.pattern;
  const double grey = p.background_grey + (p.feature_grey - p.background_grey) * coverage_[index];
  return shading_.empty() ? grey : grey * shading_[index];
}

RenderStatus CameraSimulator::digitise(std::uint64_t frame_index, GrayView out) noexcept {
  if (out.width() != width() || out.height() != height()) return RenderStatus::wrong_output_size;
  const auto& p = scene_.pattern;
  const auto& sensor = scene_.sensor;
  const NormalSampler normal;
  detail::DigitiseRow row;
  row.background = static_cast<float>(p.background_grey);
  row.contrast = static_cast<float>(p.feature_grey - p.background_grey);
  row.read = static_cast<float>(sensor.read_noise_grey);
  row.read2 = row.read * row.read;
  row.shot =
      static_cast<float>(sensor.electrons_per_grey > 0.0 ? 1.0 / sensor.electrons_per_grey : 0.0);
  row.substrate = &background_level_;
  row.interior = &feature_level_;
  row.normal = &normal;
  Xoshiro256pp rng(sensor.seed, frame_index);
  Xoshiro256ppx4 lanes(rng);
  const int w = width();
  for (int y = 0; y < height(); ++y) {
    const std::size_t offset = static_cast<std::size_t>(y) * static_cast<std::size_t>(w);
    lanes.fill(bits_.data(), static_cast<std::size_t>(w));
    detail::digitise_row(row, coverage_.data() + offset,
                         shading_.empty() ? nullptr : shading_.data() + offset, bits_.data(), w,
                         rng, out.row(y));
  }
  return RenderStatus::ok;
}

}  // namespace kiloservo::sim
