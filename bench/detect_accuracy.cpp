// SPDX-License-Identifier: MIT
// detect_accuracy: centre error of the feature detector against exact ground truth, per scene and
// method, beside the Cramér–Rao lower bound of the scene. Prints a Markdown table.
//
//   detect_accuracy [--positions N] [--seed S]
//
// Images come from sim::CameraSimulator (exact pixel integrals, known centres). For each scene:
//   RMS / max   over N seeded random stage positions (uniform over one pitch), every matched
//               feature, of the 2-D error |detected - true| in px;
//   3σ          one position, 30 noise realisations of the same optical image: 3·sqrt(mean over
//               features of var(x) + var(y)), the 2-D reproducibility;
//   found       matched / expected, where expected are the complete features whose outline lies
//               at least 1 px inside the image (closer ones may touch the border in the
//               thresholded image and are then rightly incomplete); "all" counts every complete
//               one;
//   FP          detections farther than 2 px from every complete feature;
//   CRLB        the Cramér–Rao bound of the 2-D centre error (below), and RMS / CRLB.
//
// A second table gives the systematic error against the sub-pixel phase (pixel locking): the
// stage stepped over one pixel in 20 steps along x and then along y, and at each step every
// feature's mean error along the stepped axis over 32 noise realisations: their RMS and largest
// magnitude, features 5 px or more inside the image (phase_error()). It is the part of the error
// that no averaging over noise removes, and it differs between features at different phases in the
// same image (the two rows of the default strip, say), so it biases distances between features.
//
// Cramér–Rao bound. A straight edge at position a (across the edge) of contrast C, blurred by a
// Gaussian of σ_b and integrated over unit pixels, gives pixel u of a profile across it the mean
//   I(u) = B + C·s(u - a),   s(v) = ∫_{v-½}^{v+½} Φ(w/σ_b) dw,
// with independent Gaussian noise of variance σ² = σ_n² + 1/12 (read noise and 8-bit quantisation).
// The Fisher information of one profile about a is J = Σ_u (∂I/∂a)² / σ² with
//   ∂I(u)/∂a = -C·[Φ((u + ½ - a)/σ_b) - Φ((u - ½ - a)/σ_b)],
// averaged over the sub-pixel phase of a. An edge of length L px has L independent profiles, so
// var(a) ≥ 1/(L·J) (levels, blur and orientation taken as known: a lower bound). The centre's x
// is the mean of the left and right edges (length H), its y that of the top and bottom (length W):
//   var(x_c) ≥ ½·1/(H·J),  var(y_c) ≥ ½·1/(W·J),  RMS_2D ≥ sqrt(var(x_c) + var(y_c)).
// With vignetting, C is the mean shaded contrast over the image.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "kiloservo/core/random.hpp"
#include "kiloservo/detect/feature_detector.hpp"
#include "kiloservo/sim/camera_simulator.hpp"

#ifdef KILOSERVO_HAVE_OPENCV
#include <opencv2/imgproc.hpp>
#endif

namespace {

using namespace kiloservo;

struct Scene {
  std::string name;
  sim::SceneConfig config;
  int positions_divisor = 1;  // slow (general-path) renders use fewer positions
};

std::vector<Scene> scenes() {
  std::vector<Scene> out;
  const sim::SceneConfig base;
  out.push_back({"default", base});
  for (double noise : {1.0, 4.0, 8.0}) {
    auto s = base;
    s.sensor.read_noise_grey = noise;
    out.push_back({"noise σ " + std::to_string(static_cast<int>(noise)), s});
  }
  for (double blur : {0.5, 1.5}) {
    auto s = base;
    s.optics.blur_sigma_px = blur;
    char name[32];
    std::snprintf(name, sizeof name, "blur σ %.1f", blur);
    out.push_back({name, s});
  }
  for (double rot : {2.0, -2.0}) {
    auto s = base;
    s.camera.rotation_deg = rot;
    char name[32];
    std::snprintf(name, sizeof name, "rotation %+.0f°", rot);
    out.push_back({name, s, 4});
  }
  {
    auto s = base;
    s.optics.vignetting = 0.3;
    out.push_back({"vignetting 30 %", s});
  }
  {
    auto s = base;
    s.pattern.background_grey = 200.0;
    s.pattern.feature_grey = 40.0;
    out.push_back({"dark on bright", s});
  }
  {
    // A dim frame: features 20 grey above the substrate, a tenth of their noise-free contrast.
    auto s = base;
    s.pattern.feature_grey = s.pattern.background_grey + 20.0;
    out.push_back({"contrast 20 grey", s});
  }
  {
    // Shading that one global threshold cannot follow (shading.hpp).
    auto s = base;
    s.optics.vignetting = 0.6;
    out.push_back({"vignetting 60 %", s});
    s.optics.vignetting = 0.3;
    s.pattern.feature_grey = s.pattern.background_grey + 30.0;
    out.push_back({"contrast 30 grey, vignetting 30 %", s});
  }
  {
    auto s = base;
    s.camera.width_px = 640;
    s.camera.height_px = 480;
    s.pattern.feature_width_um = 90.0;
    s.pattern.feature_height_um = 90.0;
    s.pattern.pitch_x_um = 120.0;
    s.pattern.pitch_y_um = 120.0;
    s.pattern.offset_x_um = 60.0;
    s.pattern.offset_y_um = 60.0;
    out.push_back({"squares 640×480", s, 10});
    // Soft focus, shaded and turned: the edge windows widen with the blur (edge_window.hpp).
    auto soft = s;
    soft.optics.blur_sigma_px = 2.5;
    soft.optics.vignetting = 0.3;
    soft.camera.rotation_deg = 2.0;
    out.push_back({"squares 640×480, blur σ 2.5, vignetting 30 %, rotation 2°", soft, 10});
    // Far beyond the ±5° a setup would be aligned to: rotated rectangles and squares.
    s.camera.rotation_deg = 30.0;
    out.push_back({"squares 640×480, rotation 30°", s, 10});
    auto r = base;
    r.camera.width_px = 640;
    r.camera.height_px = 480;
    r.camera.rotation_deg = -15.0;
    out.push_back({"640×480, rotation -15°", r, 10});
  }
  {
    // Narrow gaps: 228 µm wide features at a 240 µm pitch, 3.9 px apart in x, where the blur of
    // the neighbour reaches the substrate level region beyond an edge.
    auto s = base;
    s.pattern.feature_width_um = 228.0;
    out.push_back({"gaps 3.9 px", s});
  }
  {
    // Crowded on every side: 4.0 px apart in x and 5.3 px in y, no substrate clear of neighbours
    // beyond any edge.
    auto s = base;
    s.pattern.feature_width_um = 227.7;
    s.pattern.feature_height_um = 98.6;
    out.push_back({"gaps 4.0 × 5.3 px", s});
  }
  {
    // Small features, 8 × 8 px 6 px apart: edges of 8 px, where the corner margins must shrink.
    auto s = base;
    s.camera.width_px = 200;
    s.camera.height_px = 100;
    s.pattern.feature_width_um = s.pattern.feature_height_um = 8 * s.camera.um_per_px_x;
    s.pattern.pitch_x_um = s.pattern.pitch_y_um = 14 * s.camera.um_per_px_x;
    s.pattern.offset_x_um = s.pattern.offset_y_um = 7 * s.camera.um_per_px_x;
    out.push_back({"small 8×8 px", s, 10});
  }
  return out;
}

double normal_cdf(double t) { return 0.5 * std::erfc(-t / std::sqrt(2.0)); }

// The bound of the 2-D centre error, derived in the header comment.
double crlb_centre_rms(const sim::SceneConfig& scene) {
  double contrast = std::abs(scene.pattern.feature_grey - scene.pattern.background_grey);
  if (scene.optics.vignetting > 0.0) {
    // Mean of 1 - v·(r/R)² over the image rectangle: E[(r/R)²] = (W² + H²)/12 / (W² + H²)/4 = 1/3.
    contrast *= 1.0 - scene.optics.vignetting / 3.0;
  }
  const double noise2 = scene.sensor.read_noise_grey * scene.sensor.read_noise_grey + 1.0 / 12.0;
  const double sb = scene.optics.blur_sigma_px;
  double info = 0.0;
  constexpr int kPhases = 64;
  for (int k = 0; k < kPhases; ++k) {
    const double a = (k + 0.5) / kPhases;
    for (int u = -12; u <= 12; ++u) {
      const double d = contrast * (normal_cdf((u + 0.5 - a) / sb) - normal_cdf((u - 0.5 - a) / sb));
      info += d * d / noise2;
    }
  }
  info /= kPhases;
  const double w_px = scene.pattern.feature_width_um / scene.camera.um_per_px_x;
  const double h_px = scene.pattern.feature_height_um / scene.camera.um_per_px_y;
  const double var_x = 0.5 / (h_px * info);
  const double var_y = 0.5 / (w_px * info);
  return std::sqrt(var_x + var_y);
}

struct Detection {
  Vec2 centre;
};

using Detector = std::vector<Detection> (*)(ConstGrayView, bool dark, void* state);

struct DetectState {
  detect::DetectorConfig config;
  detect::DetectorWorkspace* workspace;
};

std::vector<Detection> run_kiloservo(ConstGrayView image, bool, void* state) {
  auto* s = static_cast<DetectState*>(state);
  std::vector<Detection> out;
  (void)detect::detect(image, s->config, *s->workspace);
  for (const auto& f : s->workspace->features()) out.push_back({f.centre_px});
  return out;
}

#ifdef KILOSERVO_HAVE_OPENCV
// The pipeline a user would write with OpenCV: Otsu, external contours, complete and size-gated
// boxes, and the background-subtracted grey centroid over the box grown by 2 px.
std::vector<Detection> run_opencv(ConstGrayView image, bool dark, void*) {
  const cv::Mat grey(image.height(), image.width(), CV_8UC1,
                     const_cast<std::uint8_t*>(image.data()),
                     static_cast<std::size_t>(image.stride()));
  cv::Mat binary;
  const double t = cv::threshold(
      grey, binary, 0, 255, (dark ? cv::THRESH_BINARY_INV : cv::THRESH_BINARY) | cv::THRESH_OTSU);
  const cv::Scalar background = cv::mean(grey, binary == 0);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(binary, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  std::vector<cv::Rect> boxes;
  for (const auto& c : contours) {
    const cv::Rect r = cv::boundingRect(c);
    if (r.x == 0 || r.y == 0 || r.x + r.width == image.width() || r.y + r.height == image.height())
      continue;
    if (r.width < 4 || r.height < 4) continue;
    boxes.push_back(r);
  }
  std::vector<Detection> out;
  if (boxes.empty()) return out;
  std::vector<int> ws, hs;
  for (const auto& r : boxes) {
    ws.push_back(r.width);
    hs.push_back(r.height);
  }
  std::nth_element(ws.begin(), ws.begin() + static_cast<std::ptrdiff_t>(ws.size() / 2), ws.end());
  std::nth_element(hs.begin(), hs.begin() + static_cast<std::ptrdiff_t>(hs.size() / 2), hs.end());
  const int mw = ws[ws.size() / 2];
  const int mh = hs[hs.size() / 2];
  const double b = background[0];
  (void)t;
  for (const auto& r : boxes) {
    if (std::abs(r.width - mw) > 0.25 * mw + 0.5 || std::abs(r.height - mh) > 0.25 * mh + 0.5)
      continue;
    const int x0 = std::max(r.x - 2, 0);
    const int y0 = std::max(r.y - 2, 0);
    const int x1 = std::min(r.x + r.width + 1, image.width() - 1);
    const int y1 = std::min(r.y + r.height + 1, image.height() - 1);
    double sw = 0, sx = 0, sy = 0;
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const double w = dark ? std::max(b - image(x, y), 0.0) : std::max(image(x, y) - b, 0.0);
        sw += w;
        sx += w * x;
        sy += w * y;
      }
    }
    if (sw > 0) out.push_back({{sx / sw, sy / sw}});
  }
  return out;
}
#endif

struct Row {
  double rms = 0, rms_x = 0, rms_y = 0, max = 0, three_sigma = 0, found = 0, found_all = 0;
  long fp = 0, expected = 0, truth = 0;
};

// True centres whose outline is at least `margin_px` inside the image.
bool well_inside(const sim::SceneConfig& s, Vec2 c, double margin_px = 1.0) {
  const double th = s.camera.rotation_deg * M_PI / 180.0;
  const double hw = 0.5 * s.pattern.feature_width_um / s.camera.um_per_px_x;
  const double hh = 0.5 * s.pattern.feature_height_um / s.camera.um_per_px_y;
  const double ex = hw * std::abs(std::cos(th)) + hh * std::abs(std::sin(th));
  const double ey = hw * std::abs(std::sin(th)) + hh * std::abs(std::cos(th));
  const double lo = margin_px - 0.5;
  return c.x - ex >= lo && c.y - ey >= lo && c.x + ex <= s.camera.width_px - 0.5 - margin_px &&
         c.y + ey <= s.camera.height_px - 0.5 - margin_px;
}

Row evaluate(const Scene& scene, Detector detector, void* state, int positions,
             std::uint64_t seed) {
  auto sim_or = sim::CameraSimulator::create(scene.config);
  if (!sim_or) {
    std::fprintf(stderr, "%s: %s\n", scene.name.c_str(), sim_or.error().what().c_str());
    std::exit(1);
  }
  auto& simulator = *sim_or;
  Image image(simulator.width(), simulator.height());
  const bool dark = scene.config.pattern.feature_grey < scene.config.pattern.background_grey;
  Row row;
  Xoshiro256pp rng(seed);
  double sum_sq = 0, sum_sq_x = 0, sum_sq_y = 0;
  long matched = 0, matched_expected = 0;
  for (int p = 0; p < positions; ++p) {
    const Vec2 stage{rng.uniform(0, scene.config.pattern.pitch_x_um),
                     rng.uniform(0, scene.config.pattern.pitch_y_um)};
    (void)simulator.render(stage, {}, static_cast<std::uint64_t>(p), image.view());
    const auto found = detector(image.view(), dark, state);
    std::vector<char> used(found.size(), 0);
    for (const auto& t : simulator.truth()) {
      ++row.truth;
      const bool expected = well_inside(scene.config, t.centre_px);
      row.expected += expected ? 1 : 0;
      double best = 1e9;
      std::size_t best_i = 0;
      for (std::size_t i = 0; i < found.size(); ++i) {
        const double d = norm(found[i].centre - t.centre_px);
        if (d < best) {
          best = d;
          best_i = i;
        }
      }
      if (best > 2.0) continue;
      used[best_i] = 1;
      ++matched;
      matched_expected += expected ? 1 : 0;
      sum_sq += best * best;
      const Vec2 d = found[best_i].centre - t.centre_px;
      sum_sq_x += d.x * d.x;
      sum_sq_y += d.y * d.y;
      row.max = std::max(row.max, best);
    }
    for (char u : used) row.fp += u ? 0 : 1;
  }
  row.rms = matched > 0 ? std::sqrt(sum_sq / static_cast<double>(matched)) : NAN;
  row.rms_x = matched > 0 ? std::sqrt(sum_sq_x / static_cast<double>(matched)) : NAN;
  row.rms_y = matched > 0 ? std::sqrt(sum_sq_y / static_cast<double>(matched)) : NAN;
  row.found = row.expected > 0
                  ? static_cast<double>(matched_expected) / static_cast<double>(row.expected)
                  : NAN;
  row.found_all =
      row.truth > 0 ? static_cast<double>(matched) / static_cast<double>(row.truth) : NAN;

  // Reproducibility: the optical image at stage (0, 0), 30 noise realisations.
  simulator.render_optical({}, {});
  const std::vector<sim::FeatureTruth> truth(simulator.truth().begin(), simulator.truth().end());
  std::vector<double> sx(truth.size()), sy(truth.size()), sxx(truth.size()), syy(truth.size());
  std::vector<int> n(truth.size());
  constexpr int kRealisations = 30;
  for (int k = 0; k < kRealisations; ++k) {
    (void)simulator.digitise(static_cast<std::uint64_t>(1000 + k), image.view());
    const auto found = detector(image.view(), dark, state);
    for (std::size_t j = 0; j < truth.size(); ++j) {
      for (const auto& f : found) {
        if (norm(f.centre - truth[j].centre_px) > 2.0) continue;
        const Vec2 d = f.centre - truth[j].centre_px;
        sx[j] += d.x;
        sy[j] += d.y;
        sxx[j] += d.x * d.x;
        syy[j] += d.y * d.y;
        ++n[j];
        break;
      }
    }
  }
  double var_sum = 0;
  int features = 0;
  for (std::size_t j = 0; j < truth.size(); ++j) {
    if (n[j] < kRealisations) continue;
    const double mx = sx[j] / n[j], my = sy[j] / n[j];
    var_sum += (sxx[j] / n[j] - mx * mx + syy[j] / n[j] - my * my) * n[j] / (n[j] - 1.0);
    ++features;
  }
  row.three_sigma = features > 0 ? 3.0 * std::sqrt(var_sum / features) : NAN;
  return row;
}

// The systematic error along x (axis 0) or y (axis 1): the stage stepped over one pixel in kSteps
// steps along that axis, and at each step the mean error of every feature over kRealisations
// noise realisations of the same optical image (the noise dithers the 8-bit quantisation, which
// alone would be a systematic error of its own on an edge along the pixel grid); the RMS and the
// largest magnitude of those means along the axis, over the features whose outline lies 5 px or
// more inside the image (an edge nearer the border has windows cut by it, and an error of its own
// that the main table's maximum shows). Each mean keeps a noise of its own, the
// feature's error RMS over sqrt(kRealisations): a floor of the figure.
std::array<double, 2> phase_error(const sim::SceneConfig& scene, Detector detector, void* state,
                                  int axis) {
  constexpr int kSteps = 20;
  constexpr int kRealisations = 32;
  constexpr double kInsidePx = 5.0;  // the edge pass's windows and level regions inside
  auto sim_or = sim::CameraSimulator::create(scene);
  if (!sim_or) {
    std::fprintf(stderr, "phase sweep: %s\n", sim_or.error().what().c_str());
    std::exit(1);
  }
  auto& simulator = *sim_or;
  Image image(simulator.width(), simulator.height());
  const bool dark = scene.pattern.feature_grey < scene.pattern.background_grey;
  const double um_per_px = axis == 0 ? scene.camera.um_per_px_x : scene.camera.um_per_px_y;
  double sum_sq = 0.0, largest = 0.0;
  long n = 0;
  for (int k = 0; k < kSteps; ++k) {
    const double offset = um_per_px * k / kSteps;
    simulator.render_optical(axis == 0 ? Vec2{offset, 0.0} : Vec2{0.0, offset}, {});
    const std::vector<sim::FeatureTruth> truth(simulator.truth().begin(), simulator.truth().end());
    std::vector<double> sum(truth.size(), 0.0);
    std::vector<int> count(truth.size(), 0);
    for (int r = 0; r < kRealisations; ++r) {
      (void)simulator.digitise(static_cast<std::uint64_t>(2000 + r), image.view());
      const auto found = detector(image.view(), dark, state);
      for (std::size_t j = 0; j < truth.size(); ++j) {
        for (const auto& f : found) {
          const Vec2 d = f.centre - truth[j].centre_px;
          if (norm(d) > 2.0) continue;
          sum[j] += axis == 0 ? d.x : d.y;
          ++count[j];
          break;
        }
      }
    }
    for (std::size_t j = 0; j < truth.size(); ++j) {
      if (count[j] < kRealisations) continue;  // found every time only
      if (!well_inside(scene, truth[j].centre_px, kInsidePx)) continue;
      const double mean = sum[j] / count[j];
      sum_sq += mean * mean;
      largest = std::max(largest, std::abs(mean));
      ++n;
    }
  }
  return {n > 0 ? std::sqrt(sum_sq / static_cast<double>(n)) : NAN, largest};
}

}  // namespace

int main(int argc, char** argv) {
  int positions = 200;
  std::uint64_t seed = 20240601;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--positions") == 0) positions = std::atoi(argv[i + 1]);
    if (std::strcmp(argv[i], "--seed") == 0) seed = std::strtoull(argv[i + 1], nullptr, 10);
  }
  std::printf(
      "detect_accuracy: %d random stage positions per scene (fewer for slow renders), seed "
      "%llu\n\n",
      positions, static_cast<unsigned long long>(seed));
  std::printf(
      "| scene | method | RMS px | RMS x | RMS y | max px | 3σ px | found | found (all) | FP | "
      "CRLB px | RMS/CRLB |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const auto& scene : scenes()) {
    const double bound = crlb_centre_rms(scene.config);
    detect::DetectorWorkspace workspace(detect::DetectorConfig{}, scene.config.camera.width_px,
                                        scene.config.camera.height_px);
    struct Entry {
      const char* name;
      Detector detector;
      void* state;
    };
    DetectState edge{{}, &workspace};
    DetectState paper{{}, &workspace};
    paper.config.method = detect::Method::paper;
    std::vector<Entry> entries = {{"edge-fit", run_kiloservo, &edge},
                                  {"paper", run_kiloservo, &paper}};
#ifdef KILOSERVO_HAVE_OPENCV
    entries.push_back({"opencv", run_opencv, nullptr});
#endif
    for (const auto& e : entries) {
      const Row r = evaluate(scene, e.detector, e.state,
                             std::max(positions / scene.positions_divisor, 10), seed);
      std::printf(
          "| %s | %s | %.4f | %.4f | %.4f | %.4f | %.4f | %.1f %% | %.1f %% | %ld | %.4f | %.1f "
          "|\n",
          scene.name.c_str(), e.name, r.rms, r.rms_x, r.rms_y, r.max, r.three_sigma, 100 * r.found,
          100 * r.found_all, r.fp, bound, r.rms / bound);
      std::fflush(stdout);
    }
  }

  std::printf(
      "\nSystematic error against the sub-pixel phase: the stage stepped over one pixel in 20 "
      "steps along each axis, each feature's mean error over 32 noise realisations, features 5 px "
      "or more inside the image\n\n");
  std::printf("| scene | method | x RMS px | x max px | y RMS px | y max px |\n");
  std::printf("|---|---|---|---|---|---|\n");
  for (const auto& scene : scenes()) {
    if (scene.name != "default" && scene.name.rfind("blur", 0) != 0) continue;
    detect::DetectorWorkspace workspace(detect::DetectorConfig{}, scene.config.camera.width_px,
                                        scene.config.camera.height_px);
    DetectState edge{{}, &workspace};
    const auto x = phase_error(scene.config, run_kiloservo, &edge, 0);
    const auto y = phase_error(scene.config, run_kiloservo, &edge, 1);
    std::printf("| %s | edge-fit | %.4f | %.4f | %.4f | %.4f |\n", scene.name.c_str(), x[0], x[1],
                y[0], y[1]);
#ifdef KILOSERVO_HAVE_OPENCV
    const auto ox = phase_error(scene.config, run_opencv, nullptr, 0);
    const auto oy = phase_error(scene.config, run_opencv, nullptr, 1);
    std::printf("| %s | opencv | %.4f | %.4f | %.4f | %.4f |\n", scene.name.c_str(), ox[0], ox[1],
                oy[0], oy[1]);
#endif
    std::fflush(stdout);
  }
  return 0;
}
