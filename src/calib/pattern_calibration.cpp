// SPDX-License-Identifier: MIT
#include "kiloservo/calib/pattern_calibration.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "kiloservo/detect/feature_detector.hpp"
#include "kiloservo/io/config_schema.hpp"

namespace kiloservo::calib {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;
// Parameter vector: the seven camera parameters, then a product translation per image.
enum Param { kSx = 0, kSy, kTheta, kSkew, kK1, kCx, kCy, kCamera };

struct Observation {
  Vec2 lattice_um;  // (i·pitch_x, j·pitch_y)
  Vec2 image_px;
  int view;
};

Mat2 linear_part(double sx, double sy, double theta, double skew) noexcept {
  const double cs = std::cos(theta);
  const double sn = std::sin(theta);
  const double m01 = std::tan(skew) / sy;
  const double m11 = 1.0 / sy;
  return {cs / sx, cs * m01 - sn * m11, sn / sx, sn * m01 + cs * m11};
}

// The least-squares line t = a + b·s through the points (s, t).
struct Line {
  double a = 0.0, b = 0.0;
};
Line fit_line(const double* s, const double* t, int n) noexcept {
  double ms = 0, mt = 0;
  for (int i = 0; i < n; ++i) {
    ms += s[i];
    mt += t[i];
  }
  ms /= n;
  mt /= n;
  double sst = 0, sss = 0;
  for (int i = 0; i < n; ++i) {
    sst += (s[i] - ms) * (t[i] - mt);
    sss += (s[i] - ms) * (s[i] - ms);
  }
  const double b = sss > 0 ? sst / sss : 0.0;
  return {mt - b * ms, b};
}

// Feature geometry for the edge-fit centre: half size in µm (0: the plain image of the centre).
struct FeatureShape {
  Vec2 half_um;
  double corner_margin_px = 3.0;
};

// `square`: µm per px along y is the one along x (a single line of features).
Vec2 model(const Eigen::VectorXd& p, const Observation& o, double r2_inverse,
           const FeatureShape& shape, bool square) noexcept {
  const Mat2 a = linear_part(p[kSx], square ? p[kSx] : p[kSy], p[kTheta], p[kSkew]);
  const auto t = static_cast<Eigen::Index>(kCamera + 2 * o.view);
  const Vec2 centre_um = o.lattice_um + Vec2{p[t], p[t + 1]};
  const Vec2 c{p[kCx], p[kCy]};
  const auto distort = [&](Vec2 d_um) {
    const Vec2 r = a * d_um;
    return c + (1.0 + p[kK1] * dot(r, r) * r2_inverse) * r;
  };
  if (shape.half_um.x <= 0.0 || p[kK1] == 0.0) return distort(centre_um);
  // Lines through 8 points of each distorted edge, as edge-fit fits them, and their crossings.
  constexpr int kPoints = 8;
  const Vec2 h = shape.half_um;
  const Vec2 corners[4] = {centre_um + Vec2{-h.x, -h.y}, centre_um + Vec2{h.x, -h.y},
                           centre_um + Vec2{-h.x, h.y}, centre_um + Vec2{h.x, h.y}};
  // top: TL→TR, bottom: BL→BR (t = y over s = x); left: TL→BL, right: TR→BR (t = x over s = y).
  const int ends[4][2] = {{0, 1}, {2, 3}, {0, 2}, {1, 3}};
  Line lines[4];
  for (int e = 0; e < 4; ++e) {
    const Vec2 from = corners[ends[e][0]];
    const Vec2 to = corners[ends[e][1]];
    const double length_px = norm(a * (to - from));
    const double skip = std::min(shape.corner_margin_px / std::max(length_px, 1e-9), 0.4);
    double s[kPoints], tt[kPoints];
    for (int i = 0; i < kPoints; ++i) {
      const double lambda = skip + (1.0 - 2.0 * skip) * (i + 0.5) / kPoints;
      const Vec2 u = distort(from + lambda * (to - from));
      s[i] = e < 2 ? u.x : u.y;
      tt[i] = e < 2 ? u.y : u.x;
    }
    lines[e] = fit_line(s, tt, kPoints);
  }
  Vec2 sum;
  for (int hz = 0; hz < 2; ++hz) {
    for (int vt = 2; vt < 4; ++vt) {
      const Line& l = lines[hz];
      const Line& m = lines[vt];
      const double x = (m.a + m.b * l.a) / (1.0 - m.b * l.b);
      sum += Vec2{x, l.a + l.b * x};
    }
  }
  return 0.25 * sum;
}

struct Problem {
  std::vector<Observation> observations;
  double r2_inverse = 0.0;
  FeatureShape shape;
  bool square = false;     // kSy follows kSx (not free)
  std::vector<bool> free;  // per parameter

  [[nodiscard]] Eigen::VectorXd residual(const Eigen::VectorXd& p) const {
    Eigen::VectorXd r(static_cast<Eigen::Index>(2 * observations.size()));
    for (std::size_t k = 0; k < observations.size(); ++k) {
      const Vec2 u =
          model(p, observations[k], r2_inverse, shape, square) - observations[k].image_px;
      r[static_cast<Eigen::Index>(2 * k)] = u.x;
      r[static_cast<Eigen::Index>(2 * k + 1)] = u.y;
    }
    return r;
  }
  // Central differences, over the free parameters only.
  [[nodiscard]] Eigen::MatrixXd jacobian(const Eigen::VectorXd& p,
                                         const std::vector<Eigen::Index>& columns) const {
    Eigen::MatrixXd j(static_cast<Eigen::Index>(2 * observations.size()),
                      static_cast<Eigen::Index>(columns.size()));
    for (std::size_t c = 0; c < columns.size(); ++c) {
      const Eigen::Index q = columns[c];
      double h = 1e-3;  // px, µm
      if (q == kSx || q == kSy) h = 1e-6 * std::abs(p[q]);
      if (q == kTheta || q == kSkew) h = 1e-7;
      if (q == kK1) h = 1e-6;
      Eigen::VectorXd plus = p, minus = p;
      plus[q] += h;
      minus[q] -= h;
      j.col(static_cast<Eigen::Index>(c)) = (residual(plus) - residual(minus)) / (2.0 * h);
    }
    return j;
  }
};

struct Fit {
  Eigen::VectorXd p;
  Eigen::VectorXd std;  // per parameter, 0 when fixed, inf when undetermined
  double cost = 0.0;
  int iterations = 0;
};

// Levenberg–Marquardt with Marquardt's diagonal scaling; then the covariance.
Fit solve(const Problem& problem, Eigen::VectorXd p, int max_iterations) {
  std::vector<Eigen::Index> columns;
  for (std::size_t q = 0; q < problem.free.size(); ++q) {
    if (problem.free[q]) columns.push_back(static_cast<Eigen::Index>(q));
  }
  const auto nfree = static_cast<Eigen::Index>(columns.size());
  Eigen::VectorXd r = problem.residual(p);
  double cost = r.squaredNorm();
  double lambda = 1e-3;
  Fit fit;
  for (fit.iterations = 0; fit.iterations < max_iterations; ++fit.iterations) {
    const Eigen::MatrixXd j = problem.jacobian(p, columns);
    const Eigen::MatrixXd h = j.transpose() * j;
    const Eigen::VectorXd g = j.transpose() * r;
    const double floor = 1e-12 * std::max(h.diagonal().maxCoeff(), 1e-300);
    bool improved = false;
    double previous = cost;
    while (lambda < 1e14) {
      Eigen::MatrixXd damped = h;
      for (Eigen::Index q = 0; q < nfree; ++q) damped(q, q) += lambda * std::max(h(q, q), floor);
      const Eigen::VectorXd delta = damped.ldlt().solve(-g);
      Eigen::VectorXd trial = p;
      for (Eigen::Index q = 0; q < nfree; ++q)
        trial[columns[static_cast<std::size_t>(q)]] += delta[q];
      const Eigen::VectorXd r_trial = problem.residual(trial);
      const double c_trial = r_trial.squaredNorm();
      if (std::isfinite(c_trial) && c_trial < cost) {
        p = trial;
        r = r_trial;
        cost = c_trial;
        lambda = std::max(lambda / 3.0, 1e-12);
        improved = true;
        break;
      }
      lambda *= 4.0;
    }
    if (!improved || previous - cost <= 1e-15 * previous) break;
  }
  fit.p = p;
  fit.cost = cost;
  // Covariance σ²·(JᵀJ)⁻¹ through the eigen-decomposition of the scaled normal matrix: a
  // direction it cannot see (eigenvalue ≈ 0) gives an infinite standard deviation.
  const Eigen::MatrixXd j = problem.jacobian(p, columns);
  const Eigen::MatrixXd h = j.transpose() * j;
  Eigen::VectorXd scale(nfree);
  for (Eigen::Index q = 0; q < nfree; ++q) scale[q] = h(q, q) > 0 ? 1.0 / std::sqrt(h(q, q)) : 0.0;
  const Eigen::MatrixXd hs = scale.asDiagonal() * h * scale.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(hs);
  const Eigen::VectorXd values = eigen.eigenvalues();
  const double top = values.maxCoeff();
  const auto dof = static_cast<double>(r.size() - nfree);
  const double sigma2 = dof > 0 ? cost / dof : std::numeric_limits<double>::infinity();
  fit.std = Eigen::VectorXd::Zero(p.size());
  for (Eigen::Index q = 0; q < nfree; ++q) {
    double variance = 0.0;
    bool undetermined = scale[q] == 0.0;
    for (Eigen::Index e = 0; e < nfree; ++e) {
      const double v = eigen.eigenvectors()(q, e);
      if (values[e] <= 1e-13 * top) {
        if (std::abs(v) > 1e-6) undetermined = true;
        continue;
      }
      variance += v * v / values[e];
    }
    fit.std[columns[static_cast<std::size_t>(q)]] = undetermined
                                                        ? std::numeric_limits<double>::infinity()
                                                        : std::sqrt(sigma2 * variance) * scale[q];
  }
  return fit;
}

std::string num(double v, int digits = 4) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*g", digits, v);
  return buffer;
}

}  // namespace

Error validate(const CalibrationOptions& o) {
  Error errors;
  const auto positive = [&](const char* name, double v) {
    if (!(std::isfinite(v) && v > 0)) {
      errors.add(std::string(name) + " " + io::format_number(v) + ": must be a number > 0");
    }
  };
  positive("pitch_x_um", o.pitch_x_um);
  positive("pitch_y_um", o.pitch_y_um);
  if (!(o.max_aspect_ratio >= 1.0)) errors.add("max_aspect_ratio: must be >= 1");
  if (o.max_iterations < 1) errors.add("max_iterations: must be >= 1");
  return errors;
}

Expected<CalibrationResult> calibrate(std::span<const CalibrationView> views, int width_px,
                                      int height_px, const CalibrationOptions& options) {
  if (Error e = validate(options); !e.empty()) return e;
  if (views.empty()) return Error("calibrate: no images: needs at least one");
  if (width_px < 3 || height_px < 3) {
    return Error("calibrate: image size " + std::to_string(width_px) + " x " +
                 std::to_string(height_px) + ": must be at least 3 x 3 px");
  }
  Error errors;
  Problem problem;
  CalibrationResult result;
  std::vector<Vec2> sizes;              // feature sizes (px), for the edge-fit centre
  bool seen_x = false, seen_y = false;  // the lattice's axes, in any image
  for (std::size_t v = 0; v < views.size(); ++v) {
    auto indexed =
        index_lattice(views[v].centres_px, width_px, height_px, views[v].name, options.indexing);
    if (!indexed) {
      errors.merge(indexed.error());
      continue;
    }
    for (std::size_t q = 0; q < views[v].sizes_px.size(); ++q)
      sizes.push_back(views[v].sizes_px[q]);
    for (const auto& point : indexed->points) {
      problem.observations.push_back(
          {{point.index.i * options.pitch_x_um, point.index.j * options.pitch_y_um},
           point.centre_px,
           static_cast<int>(v)});
    }
    result.rejected += static_cast<int>(indexed->rejected_px.size());
    seen_x = seen_x || indexed->columns >= 2;
    seen_y = seen_y || indexed->rows >= 2;
  }
  if (!errors.empty()) return errors;
  // A single line of features (every image a row, or every image a column) shows the scale
  // along one lattice axis only: the pixels are then taken as square and unskewed.
  const bool line = !(seen_x && seen_y);
  const auto k_views = static_cast<Eigen::Index>(views.size());
  const auto n = static_cast<Eigen::Index>(problem.observations.size());
  result.points = static_cast<int>(n);

  // Step 1, linear: u = M·P + t_view.
  Eigen::MatrixXd design = Eigen::MatrixXd::Zero(n, 2 + k_views);
  Eigen::MatrixXd target(n, 2);
  for (Eigen::Index k = 0; k < n; ++k) {
    const Observation& o = problem.observations[static_cast<std::size_t>(k)];
    design(k, 0) = o.lattice_um.x;
    design(k, 1) = o.lattice_um.y;
    design(k, 2 + o.view) = 1.0;
    target(k, 0) = o.image_px.x;
    target(k, 1) = o.image_px.y;
  }
  const Eigen::MatrixXd solution = design.colPivHouseholderQr().solve(target);
  Mat2 m{solution(0, 0), solution(1, 0), solution(0, 1), solution(1, 1)};
  if (line && seen_x) {
    m.b = -m.c;  // M = [[a, -c], [c, a]]: a rotation over a scale
    m.d = m.a;
  } else if (line) {
    m.a = m.d;
    m.c = -m.b;
  }
  const double theta = std::atan2(m.c, m.a);
  // Rᵀ·M = [[1/sx, tan(skew)/sy], [0, 1/sy]]
  const double cs = std::cos(theta), sn = std::sin(theta);
  const double inv_sx = cs * m.a + sn * m.c;
  const double upper = cs * m.b + sn * m.d;
  const double inv_sy = -sn * m.b + cs * m.d;
  if (!(inv_sx > 0 && inv_sy > 0) || !std::isfinite(inv_sx + inv_sy + upper)) {
    return Error(
        "calibrate: the lattice found is degenerate (the features do not span two "
        "directions)");
  }
  CameraParams linear;
  linear.um_per_px_x = 1.0 / inv_sx;
  linear.um_per_px_y = 1.0 / inv_sy;
  linear.rotation_deg = theta * kDeg;
  linear.skew_deg = line ? 0.0 : std::atan(upper / inv_sy) * kDeg;
  linear.k1 = 0.0;
  linear.principal_point_px = {0.5 * (width_px - 1), 0.5 * (height_px - 1)};
  linear.distortion_radius_px = TelecentricCamera::diagonal_radius_px(width_px, height_px);
  const double aspect = linear.um_per_px_x / linear.um_per_px_y;
  if (aspect > options.max_aspect_ratio || aspect < 1.0 / options.max_aspect_ratio) {
    return Error("calibrate: pitch " + num(options.pitch_x_um) + " x " + num(options.pitch_y_um) +
                 " um: gives " + num(linear.um_per_px_x) + " um/px along x but " +
                 num(linear.um_per_px_y) + " along y (ratio " + num(aspect) +
                 "): the pitch does not match the pattern's lattice (ratio must be within 1/" +
                 num(options.max_aspect_ratio) + " .. " + num(options.max_aspect_ratio) + ")");
  }
  if (std::abs(linear.skew_deg) > 10.0) {
    return Error("calibrate: skew " + num(linear.skew_deg) +
                 " deg: must be in [-10, 10]: the pitch does not match the pattern's lattice");
  }
  const Eigen::Index parameters = kCamera + 2 * k_views - (line ? 2 : 0);
  if (n * 2 <= parameters) {
    return Error("calibrate: " + std::to_string(n) + " features in " + std::to_string(k_views) +
                 " images: too few for the " + std::to_string(parameters) +
                 " parameters (needs more than half as many features)");
  }
  if (line) {
    const char* seen = seen_x ? "um_per_px_x" : "um_per_px_y";
    const char* unseen = seen_x ? "um_per_px_y" : "um_per_px_x";
    result.warnings.push_back(std::string(unseen) + " and skew_deg are not observable from a " +
                              (seen_x ? "single row" : "single column") +
                              " of features: square pixels assumed (" + unseen + " = " + seen +
                              ", skew 0)");
  }
  result.linear = linear;

  // Step 2, nonlinear.
  if (options.model_edge_fit_centre && !sizes.empty()) {
    std::vector<double> w, h;
    for (const Vec2& s : sizes) {
      w.push_back(s.x);
      h.push_back(s.y);
    }
    std::nth_element(w.begin(), w.begin() + static_cast<std::ptrdiff_t>(w.size() / 2), w.end());
    std::nth_element(h.begin(), h.begin() + static_cast<std::ptrdiff_t>(h.size() / 2), h.end());
    problem.shape.half_um = {0.5 * w[w.size() / 2] * linear.um_per_px_x,
                             0.5 * h[h.size() / 2] * linear.um_per_px_y};
    problem.shape.corner_margin_px = options.corner_margin_px;
  }
  const double radius = linear.distortion_radius_px;
  problem.r2_inverse = 1.0 / (radius * radius);
  Eigen::VectorXd p(kCamera + 2 * k_views);
  p[kSx] = linear.um_per_px_x;
  p[kSy] = linear.um_per_px_y;
  p[kTheta] = theta;
  p[kSkew] = linear.skew_deg / kDeg;
  p[kK1] = 0.0;
  p[kCx] = linear.principal_point_px.x;
  p[kCy] = linear.principal_point_px.y;
  const Mat2 a_inv = linear_part(p[kSx], p[kSy], p[kTheta], p[kSkew]).inverse();
  for (Eigen::Index v = 0; v < k_views; ++v) {
    const Vec2 t{solution(2 + v, 0), solution(2 + v, 1)};
    const Vec2 translation = a_inv * (t - linear.principal_point_px);
    p[kCamera + 2 * v] = translation.x;
    p[kCamera + 2 * v + 1] = translation.y;
  }
  problem.free.assign(static_cast<std::size_t>(p.size()), true);
  problem.square = line;
  if (line) problem.free[kSy] = problem.free[kSkew] = false;
  const Eigen::VectorXd start = p;  // the linear camera, k1 = 0, the principal point centred
  Fit fit = solve(problem, p, options.max_iterations);
  const double k1_corner_std = fit.std[kK1] * radius;
  const double pp_std = std::max(fit.std[kCx], fit.std[kCy]);
  const std::string view_size = std::to_string(width_px) + " x " + std::to_string(height_px);
  if (!(k1_corner_std <= options.max_k1_corner_std_px)) {
    result.k1_estimated = false;
    result.principal_point_estimated = false;
    const std::string why = std::isfinite(k1_corner_std)
                                ? "its standard deviation moves the image corners by " +
                                      num(k1_corner_std, 3) + " px (more than " +
                                      num(options.max_k1_corner_std_px, 3) + ")"
                                : "these images cannot tell it from the other parameters";
    result.warnings.push_back("k1 is not observable from these images (" + view_size +
                              " px): " + why + ": held at 0");
    result.warnings.push_back(
        "the principal point is not observable without distortion: held at the image centre (" +
        num(linear.principal_point_px.x) + ", " + num(linear.principal_point_px.y) + ")");
  } else if (!(pp_std <= options.max_principal_point_std_px)) {
    result.principal_point_estimated = false;
    result.warnings.push_back("the principal point is not observable from these images (" +
                              view_size + " px): standard deviation " + num(pp_std, 3) +
                              " px (more than " + num(options.max_principal_point_std_px, 3) +
                              "): held at the image centre (" + num(linear.principal_point_px.x) +
                              ", " + num(linear.principal_point_px.y) + ")");
  }
  // Again with those held, from the linear camera: the first fit's translations went with its
  // principal point, and where that wandered off (a strip: the fit's 200 iterations took it 1800
  // px away) they were no start for one held at the centre (the refit from them diverged to
  // um_per_px_y = -2984).
  if (!result.k1_estimated || !result.principal_point_estimated) {
    p = start;
    if (result.k1_estimated) p[kK1] = fit.p[kK1];
    problem.free[kCx] = problem.free[kCy] = false;
    problem.free[kK1] = result.k1_estimated;
    fit = solve(problem, p, options.max_iterations);
  }

  result.iterations = fit.iterations;
  CameraParams& out = result.params;
  out.um_per_px_x = fit.p[kSx];
  out.um_per_px_y = line ? fit.p[kSx] : fit.p[kSy];
  out.rotation_deg = fit.p[kTheta] * kDeg;
  out.skew_deg = fit.p[kSkew] * kDeg;
  out.k1 = fit.p[kK1];
  out.principal_point_px = {fit.p[kCx], fit.p[kCy]};
  out.distortion_radius_px = radius;
  result.std = {fit.std[kSx],
                fit.std[line ? kSx : kSy],
                fit.std[kTheta] * kDeg,
                fit.std[kSkew] * kDeg,
                fit.std[kK1],
                fit.std[kCx],
                fit.std[kCy]};
  for (Eigen::Index v = 0; v < k_views; ++v) {
    result.translations_um.push_back({fit.p[kCamera + 2 * v], fit.p[kCamera + 2 * v + 1]});
  }
  const Eigen::VectorXd r = problem.residual(fit.p);
  double sum = 0.0;
  for (Eigen::Index k = 0; k < n; ++k) {
    const double d2 = r[2 * k] * r[2 * k] + r[2 * k + 1] * r[2 * k + 1];
    sum += d2;
    result.max_residual_px = std::max(result.max_residual_px, std::sqrt(d2));
  }
  result.rms_residual_px = std::sqrt(sum / static_cast<double>(n));
  if (auto camera = TelecentricCamera::create(out); !camera) return camera.error();
  return result;
}

Expected<CalibrationResult> calibrate_images(std::span<const ConstGrayView> images,
                                             std::span<const std::string> names,
                                             const CalibrationOptions& options,
                                             const detect::DetectorConfig& detector) {
  if (images.empty()) return Error("calibrate: no images: needs at least one");
  Error errors;
  for (std::size_t k = 1; k < images.size(); ++k) {
    if (images[k].width() != images[0].width() || images[k].height() != images[0].height()) {
      errors.add(names[k] + ": " + std::to_string(images[k].width()) + " x " +
                 std::to_string(images[k].height()) + " px: every image must have the size of " +
                 names[0] + " (" + std::to_string(images[0].width()) + " x " +
                 std::to_string(images[0].height()) + ")");
    }
  }
  if (!errors.empty()) return errors;
  detect::DetectorConfig config = detector;
  config.method = detect::Method::edge_fit;
  if (Error invalid = detect::validate(config); !invalid.empty()) return invalid;
  detect::DetectorWorkspace workspace(config, images[0].width(), images[0].height());
  std::vector<CalibrationView> views;
  for (std::size_t k = 0; k < images.size(); ++k) {
    const auto status = detect::detect(images[k], config, workspace);
    if (status != detect::DetectStatus::ok && status != detect::DetectStatus::too_many_features) {
      errors.add(names[k] + ": detection: " + detect::to_string(status));
      continue;
    }
    CalibrationView view{names[k], {}, {}};
    for (const auto& f : workspace.features()) {
      view.centres_px.push_back(f.centre_px);
      view.sizes_px.push_back({f.width_px, f.height_px});
    }
    views.push_back(std::move(view));
  }
  if (!errors.empty()) return errors;
  return calibrate(views, images[0].width(), images[0].height(), options);
}

}  // namespace kiloservo::calib
