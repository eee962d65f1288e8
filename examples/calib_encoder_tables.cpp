// SPDX-License-Identifier: MIT
// The calibration and encoder tables: every figure measured on frames rendered by
// sim::CameraSimulator, against the exact truth (the camera model and stage positions rendered).
//
//   calib_encoder_tables [--quick]     (--quick: 1,000 instead of 10,000 frames with defects)
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "kiloservo/calib/pattern_calibration.hpp"
#include "kiloservo/core/random.hpp"
#include "kiloservo/detect/feature_detector.hpp"
#include "kiloservo/encoder/frame_encoder.hpp"
#include "kiloservo/sim/camera_simulator.hpp"

namespace {

using namespace kiloservo;

struct Views {
  std::vector<calib::CalibrationView> views;
  double detection_rms_px = 0.0;  // detected centres against the truth
};

Views render_views(const sim::SceneConfig& scene, const std::vector<Vec2>& stages) {
  auto simulator = sim::CameraSimulator::create(scene);
  if (!simulator) {
    std::fprintf(stderr, "%s\n", simulator.error().what().c_str());
    std::exit(1);
  }
  Image image(simulator->width(), simulator->height());
  const detect::DetectorConfig config;
  detect::DetectorWorkspace ws(config, image.width(), image.height());
  Views out;
  double sum = 0.0;
  int n = 0;
  for (std::size_t k = 0; k < stages.size(); ++k) {
    (void)simulator->render(stages[k], {}, k, image.view());
    (void)detect::detect(image.view(), config, ws);
    calib::CalibrationView view{"frame" + std::to_string(k), {}, {}};
    for (const auto& f : ws.features()) {
      view.centres_px.push_back(f.centre_px);
      view.sizes_px.push_back({f.width_px, f.height_px});
      double best = 1e9;
      for (const auto& t : simulator->truth())
        best = std::min(best, norm(f.centre_px - t.centre_px));
      sum += best * best;
      ++n;
    }
    out.views.push_back(std::move(view));
  }
  out.detection_rms_px = std::sqrt(sum / std::max(n, 1));
  return out;
}

void calibration_case(const char* name, const sim::SceneConfig& scene,
                      const std::vector<Vec2>& stages) {
  const Views v = render_views(scene, stages);
  const auto& c = scene.camera;
  auto r = calib::calibrate(v.views, c.width_px, c.height_px, calib::CalibrationOptions{});
  std::printf("\n### %s: %d x %d px, %zu stage positions\n\n", name, c.width_px, c.height_px,
              stages.size());
  if (!r) {
    std::printf("error: %s\n", r.error().what().c_str());
    return;
  }
  const calib::CameraParams truth = sim::camera_params(c);
  const double corner_px =
      std::abs(c.k1) * calib::TelecentricCamera::diagonal_radius_px(c.width_px, c.height_px);
  std::printf("| parameter | truth | estimate | error | std |\n|---|---|---|---|---|\n");
  const auto row = [](const char* p, double t, double e, double s, const char* unit, double scale,
                      const char* eunit) {
    std::printf("| %s | %.6g | %.6g | %.3g %s | %.3g%s |\n", p, t, e, (e - t) * scale, eunit, s,
                unit);
  };
  row("um_per_px_x", truth.um_per_px_x, r->params.um_per_px_x, r->std.um_per_px_x, "",
      1e6 / truth.um_per_px_x, "ppm");
  row("um_per_px_y", truth.um_per_px_y, r->params.um_per_px_y, r->std.um_per_px_y, "",
      1e6 / truth.um_per_px_y, "ppm");
  row("rotation_deg", truth.rotation_deg, r->params.rotation_deg, r->std.rotation_deg, "", 1.0,
      "deg");
  row("skew_deg", truth.skew_deg, r->params.skew_deg, r->std.skew_deg, "", 1.0, "deg");
  if (truth.k1 != 0.0) {
    row("k1", truth.k1, r->params.k1, r->std.k1, "", 100.0 / truth.k1, "%");
  } else {
    row("k1", truth.k1, r->params.k1, r->std.k1, "", 1.0, "");
  }
  row("principal_point_x", truth.principal_point_px.x, r->params.principal_point_px.x,
      r->std.principal_point_x, "", 1.0, "px");
  row("principal_point_y", truth.principal_point_px.y, r->params.principal_point_px.y,
      r->std.principal_point_y, "", 1.0, "px");
  std::printf(
      "\ncorner displacement by k1: %.2f px; features: %d (%d off the lattice); residual "
      "RMS %.4f px (vector), detection error RMS against the truth %.4f px; %d LM "
      "iterations\n",
      corner_px, r->points, r->rejected, r->rms_residual_px, v.detection_rms_px, r->iterations);
  for (const auto& w : r->warnings) std::printf("warning: %s\n", w.c_str());
}

struct EncoderRun {
  double rms_um = 0.0, max_um = 0.0;
  std::size_t frames = 0, ok = 0, wrong_ok = 0, tracked = 0;
  std::size_t first_fault = 0;
  const char* first_fault_name = "-";
};

using Motion = std::function<std::pair<Vec2, Vec2>(double)>;

EncoderRun run_encoder(const sim::SceneConfig& scene, const calib::TelecentricCamera& camera,
                       const Motion& motion, std::size_t frames) {
  auto simulator = sim::CameraSimulator::create(scene);
  encoder::FrameEncoderConfig config;
  config.encoder.pitch_x_um = scene.pattern.pitch_x_um;
  config.encoder.pitch_y_um = scene.pattern.pitch_y_um;
  auto fe =
      encoder::FrameEncoder::create(config, camera, scene.camera.width_px, scene.camera.height_px);
  if (!simulator || !fe) std::exit(1);
  Image image(simulator->width(), simulator->height());
  EncoderRun r;
  r.frames = frames;
  Vec2 origin;
  double sum = 0.0;
  for (std::size_t k = 0; k < frames; ++k) {
    const double t = static_cast<double>(k) / scene.camera.fps;
    const auto [p, v] = motion(t);
    (void)simulator->render(p, v, k, image.view());
    if (k == 0) origin = p;
    const auto status = fe->step(image.view(), t);
    r.tracked += fe->track_status() == detect::TrackStatus::tracked;
    const double e = norm(fe->encoder().output().position_um - (p - origin));
    if (status == encoder::EncoderStatus::ok) {
      ++r.ok;
      sum += e * e;
      r.max_um = std::max(r.max_um, e);
      if (e > 1.0) ++r.wrong_ok;
    } else if (r.first_fault == 0) {
      r.first_fault = k;
      r.first_fault_name = encoder::to_string(status);
    }
  }
  r.rms_um = std::sqrt(sum / static_cast<double>(std::max<std::size_t>(r.ok, 1)));
  return r;
}

void encoder_row(const char* name, const EncoderRun& r) {
  char fault[64] = "none";
  if (r.first_fault > 0) {
    std::snprintf(fault, sizeof fault, "%s at frame %zu", r.first_fault_name, r.first_fault);
  }
  std::printf("| %s | %zu | %zu | %.4f | %.4f | %zu | %s | %.1f %% |\n", name, r.frames, r.ok,
              r.rms_um, r.max_um, r.wrong_ok, fault,
              100.0 * static_cast<double>(r.tracked) / static_cast<double>(r.frames));
}

}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  std::printf("## Calibration (edge-fit centres of rendered frames; truth = the rendered model)\n");
  sim::SceneConfig vga;
  vga.camera.width_px = 640;
  vga.camera.height_px = 480;
  vga.camera.um_per_px_x = 3.08;
  vga.camera.um_per_px_y = 3.11;
  vga.camera.rotation_deg = 0.7;
  vga.camera.skew_deg = 0.2;
  vga.camera.k1 = 0.00125;  // corners move 0.5 px
  vga.camera.principal_point_x = 331.0;
  vga.camera.principal_point_y = 228.0;
  Xoshiro256pp rng(2024);
  std::vector<Vec2> stages;
  for (int k = 0; k < 6; ++k) stages.push_back({rng.uniform(-500, 500), rng.uniform(-300, 300)});
  calibration_case("Full frames, k1 moving the corners by 0.5 px", vga, stages);
  sim::SceneConfig vga2 = vga;
  vga2.camera.k1 = 0.005;  // 2 px
  vga2.camera.rotation_deg = -1.3;
  calibration_case("Full frames, k1 moving the corners by 2 px", vga2, stages);
  sim::SceneConfig vga3 = vga;
  vga3.camera.k1 = 0.00125;
  calibration_case("Full frames, one stage position", vga3, {stages[0]});
  const sim::SceneConfig strip;
  calibration_case("The default strip", strip, {{0, 0}, {37, 3}, {-91, -4}});
  // The strip's y scale rests on its two rows, 37 px apart: an edge error of 0.002 px that depends
  // on the edges' phase on the pixel grid is 50 ppm there, and three frames hold three phases.
  // Twelve positions spread over a pitch in x and over the ±6 µm in y where both rows are
  // complete sample the phases.
  std::vector<Vec2> spread;
  for (int k = 0; k < 12; ++k) spread.push_back({rng.uniform(-120, 120), rng.uniform(-6, 6)});
  calibration_case("The default strip, 12 positions", strip, spread);

  std::printf(
      "\n## Encoder (the default strip, 1 kHz, 100 us exposure motion blur; tracking "
      "detection)\n\n");
  std::printf(
      "| sequence | frames | ok | error RMS um | error max um | ok but wrong (> 1 um) | "
      "first fault | tracked frames |\n|---|---|---|---|---|---|---|---|\n");
  auto truth_camera = *calib::TelecentricCamera::create(sim::camera_params(strip.camera));
  const auto constant = [](Vec2 v) {
    return Motion([v](double t) { return std::pair<Vec2, Vec2>{t * v, v}; });
  };
  encoder_row("20 mm/s along x", run_encoder(strip, truth_camera, constant({20000, 0}), 2000));
  encoder_row("100 mm/s along x", run_encoder(strip, truth_camera, constant({100000, 0}), 2000));
  encoder_row("20 mm/s along y", run_encoder(strip, truth_camera, constant({0, 20000}), 2000));
  encoder_row("15, 9 mm/s diagonal",
              run_encoder(strip, truth_camera, constant({15000, 9000}), 2000));
  sim::SceneConfig defects = strip;
  defects.pattern.missing_fraction = 0.02;
  defects.pattern.seed = 77;
  encoder_row("20 mm/s, 2 % missing features",
              run_encoder(defects, truth_camera, constant({20000, 0}), quick ? 1000 : 10000));
  // Defocused: the blur of the neighbours, 6.5 px apart along x, reaches into the edge windows,
  // and a feature at the image border, with no neighbour to balance it, errs by up to 0.26 px at
  // σ 2.5 px (the encoder's consistency gate leaves such a centre out).
  for (const double blur : {2.0, 2.5}) {
    sim::SceneConfig defocused = strip;
    defocused.optics.blur_sigma_px = blur;
    char name[64];
    std::snprintf(name, sizeof name, "20 mm/s, defocused: blur %.1f px", blur);
    encoder_row(name, run_encoder(defocused, truth_camera, constant({20000, 0}), 2000));
  }
  const double a = 5e6;
  encoder_row("from rest at 5 m/s^2 along y (half a pitch/frame at frame 12)",
              run_encoder(strip, truth_camera, Motion([a](double t) {
                            return std::pair<Vec2, Vec2>{{0, 0.5 * a * t * t}, {0, a * t}};
                          }),
                          40));
  encoder_row("from rest at 5 m/s^2 along x (half a pitch/frame at frame 24)",
              run_encoder(strip, truth_camera, Motion([a](double t) {
                            return std::pair<Vec2, Vec2>{{0.5 * a * t * t, 0}, {a * t, 0}};
                          }),
                          60));
  encoder_row("a jump of 0.6 pitch along x at rest (frame 11)",
              run_encoder(strip, truth_camera, Motion([](double t) {
                            return std::pair<Vec2, Vec2>{{t < 0.0105 ? 0.0 : 144.0, 0.0}, {}};
                          }),
                          30));
  // With the camera as calibrated from three strip frames instead of the truth.
  const Views v = render_views(strip, {{0, 0}, {37, 3}, {-91, -4}});
  auto calibrated = calib::calibrate(v.views, 619, 75, calib::CalibrationOptions{});
  if (calibrated) {
    auto camera = *calib::TelecentricCamera::create(calibrated->params);
    encoder_row("20 mm/s, camera calibrated from the strip",
                run_encoder(strip, camera, constant({20000, 0}), 2000));
  }
  return 0;
}
