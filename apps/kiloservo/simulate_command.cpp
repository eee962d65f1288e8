// SPDX-License-Identifier: MIT
// kiloservo simulate [--config F] [--mode stop-and-go|constant-velocity] [--duration S]
//                    [--report DIR]
// The closed loop in simulation (control/closed_loop.hpp); writes DIR/summary.json,
// DIR/log.csv and DIR/*.png, and prints the summary.
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "command.hpp"
#include "kiloservo/config.hpp"
#include "kiloservo/control/closed_loop.hpp"
#include "kiloservo/io/atomic_file.hpp"
#include "kiloservo/io/line_plot.hpp"
#include "loop_summary.hpp"

namespace kiloservo::apps {
namespace {

struct SimulateOptions {
  std::string config;
  std::string mode;
  double duration_s = 3.0;
  std::string report;
};

nlohmann::json summary_json(const control::ClosedLoopResult& r, const std::string& mode,
                            double duration_s) {
  nlohmann::json j = loop_summary_json(r);
  j["mode"] = mode;
  j["duration_s"] = duration_s;
  j["feature_crossings"] = r.crossings.size();
  j["steps"] = r.steps.size();
  j["real_time_factor"] = r.wall_s > 0 ? duration_s / r.wall_s : 0.0;
  return j;
}

std::string log_csv(const control::ClosedLoopResult& r) {
  std::ostringstream s;
  s.precision(10);
  s << "t_s,true_x_um,true_y_um,measured_x_um,measured_y_um,reference_x_um,reference_y_um,"
       "velocity_x_um_s,velocity_y_um_s,acceleration_x_um_s2,acceleration_y_um_s2,force_x_n,"
       "force_y_n,detect_us,status\n";
  for (const auto& f : r.frames) {
    s << f.t_s << ',' << f.true_um.x << ',' << f.true_um.y << ',' << f.measured_um.x << ','
      << f.measured_um.y << ',' << f.reference_um.x << ',' << f.reference_um.y << ','
      << f.velocity_um_s.x << ',' << f.velocity_um_s.y << ',' << f.acceleration_um_s2.x << ','
      << f.acceleration_um_s2.y << ',' << f.force_n.x << ',' << f.force_n.y << ',' << f.detect_us
      << ',' << f.status << '\n';
  }
  return s.str();
}

Error write_plots(const control::ClosedLoopResult& r, const std::string& dir, bool cv) {
  Error errors;
  using io::PlotSeries;
  // Decimate long runs to at most ~20000 points per series.
  const std::size_t n = r.frames.size();
  const std::size_t step = std::max<std::size_t>(1, n / 20000);
  PlotSeries px{"true x", {}, {}}, rx{"reference x", {}, {}, PlotSeries::Style::kDashed};
  PlotSeries vx{"velocity x", {}, {}}, ex{"error x", {}, {}}, ey{"error y", {}, {}};
  for (std::size_t i = 0; i < n; i += step) {
    const auto& f = r.frames[i];
    px.x.push_back(f.t_s);
    px.y.push_back(f.true_um.x);
    rx.x.push_back(f.t_s);
    rx.y.push_back(f.reference_um.x);
    vx.x.push_back(f.t_s);
    vx.y.push_back(f.velocity_um_s.x * 1e-3);
    ex.x.push_back(f.t_s);
    ex.y.push_back(f.reference_um.x - f.true_um.x);
    ey.x.push_back(f.t_s);
    ey.y.push_back(f.reference_um.y - f.true_um.y);
  }
  io::LinePlot time_plot{"closed loop: position, velocity, tracking error",
                         "time (s)",
                         {{"position (µm)", {px, rx}},
                          {"velocity (mm/s)", {vx}},
                          {"reference − true (µm)", {ex, ey}}}};
  if (auto w = io::write_line_plot(dir + "/time.png", time_plot); !w) errors.merge(w.error());
  if (cv && !r.crossings.empty()) {
    PlotSeries vc{"velocity at each feature", {}, {}, PlotSeries::Style::kMarkers};
    for (const auto& c : r.crossings) {
      vc.x.push_back(c.t_s);
      vc.y.push_back(c.velocity_um_s * 1e-3);
    }
    io::LinePlot p{
        "velocity over each feature", "time of the crossing (s)", {{"velocity (mm/s)", {vc}}}};
    if (auto w = io::write_line_plot(dir + "/feature_velocity.png", p); !w) errors.merge(w.error());
  }
  if (!cv && !r.steps.empty()) {
    io::PlotPanel panel{"|true − target| (µm)", {}};
    io::PlotPanel zoom{"|true − target| (µm), ±2 µm", {}};
    for (std::size_t i = 0; i < r.steps.size() && i < 12; ++i) {
      const auto& s = r.steps[i];
      PlotSeries e{"step " + std::to_string(i + 1), s.t_ms, s.error_um};
      panel.series.push_back(e);
      PlotSeries z{"", {}, {}};
      for (std::size_t j = 0; j < s.t_ms.size(); ++j) {
        z.x.push_back(s.t_ms[j]);
        z.y.push_back(std::min(s.error_um[j], 2.0));
      }
      zoom.series.push_back(z);
    }
    io::LinePlot p{"stop-and-go steps", "time since the step began (ms)", {panel, zoom}};
    if (auto w = io::write_line_plot(dir + "/steps.png", p); !w) errors.merge(w.error());
  }
  return errors;
}

int run_simulate(const SimulateOptions& o) {
  auto config = load_config(o.config);
  if (!config) return report("simulate", config.error());
  control::ClosedLoopConfig c;
  c.scene = config->scene;
  c.stage = config->stage;
  c.control = config->control;
  c.detector = config->detect;
  const std::string mode = o.mode.empty() ? config->task.mode : o.mode;
  if (mode != "stop-and-go" && mode != "constant-velocity") {
    return report("simulate",
                  Error("--mode " + mode + ": must be stop-and-go or constant-velocity"));
  }
  c.mode =
      mode == "stop-and-go" ? control::LoopMode::kStopAndGo : control::LoopMode::kConstantVelocity;
  c.velocity_um_s = config->task.velocity_um_s;
  c.duration_s = o.duration_s;
  const bool show_progress = o.duration_s > 5.0;
  auto result = control::run_closed_loop(c, [&](double t) {
    if (show_progress) std::fprintf(stderr, "\rsimulate: %.0f / %.0f s", t, o.duration_s);
  });
  if (show_progress) std::fprintf(stderr, "\n");
  if (!result) return report("simulate", result.error());
  const auto summary = summary_json(*result, mode, o.duration_s);
  if (!o.report.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(o.report, ec);
    if (ec) return report("simulate", Error("--report " + o.report + ": " + ec.message()));
    Error errors;
    if (auto w = io::write_file_atomically(o.report + "/summary.json", summary.dump(2) + "\n"); !w)
      errors.merge(w.error());
    if (auto w = io::write_file_atomically(o.report + "/log.csv", log_csv(*result)); !w)
      errors.merge(w.error());
    errors.merge(write_plots(*result, o.report, c.mode == control::LoopMode::kConstantVelocity));
    if (!errors.empty()) return report("simulate", errors);
  }
  std::cout << summary.dump(2) << '\n';
  return 0;
}

}  // namespace

Command add_simulate_command(CLI::App& parent) {
  auto o = std::make_shared<SimulateOptions>();
  auto* app = parent.add_subcommand("simulate",
                                    "closed loop in simulation: stage, camera, "
                                    "detection, encoder, trajectory, controller");
  app->add_option("--config", o->config, "TOML file applied over the embedded default");
  app->add_option("--mode", o->mode, "stop-and-go or constant-velocity (default: task.mode)");
  app->add_option("--duration", o->duration_s, "simulated seconds")
      ->check(CLI::Range(1e-3, 3600.0));
  app->add_option("--report", o->report, "directory for summary.json, log.csv and plots");
  return {app, [o] { return run_simulate(*o); }};
}

}  // namespace kiloservo::apps
