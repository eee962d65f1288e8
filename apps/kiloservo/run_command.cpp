// SPDX-License-Identifier: MIT
// kiloservo run [--camera virtual|aravis:ID|files:GLOB] [--config F] [--duration S] [--report DIR]
// The real-time loop (runtime/runtime.hpp) on frames from a camera: the virtual GigE Vision
// camera with its simulated stage in this process (default), a real camera through Aravis, or
// image files. Writes DIR/summary.json, DIR/log.csv and DIR/*.png like `simulate`, and prints the
// summary. Ctrl-C stops the stage safely and still writes the report.
#include <nlohmann/json.hpp>

#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <thread>

#include "command.hpp"
#include "kiloservo/camera/aravis_camera.hpp"
#include "kiloservo/camera/file_source.hpp"
#include "kiloservo/camera/virtual_camera.hpp"
#include "kiloservo/config.hpp"
#include "kiloservo/io/atomic_file.hpp"
#include "kiloservo/io/line_plot.hpp"
#include "kiloservo/runtime/runtime.hpp"
#include "loop_summary.hpp"

namespace kiloservo::apps {
namespace {

constexpr int kMaxSkippedFrames = 5;

std::atomic<bool> g_interrupted{false};
extern "C" void on_sigint(int /*signal*/) { g_interrupted.store(true); }

nlohmann::json summary_json(const runtime::RuntimeResult& r, const RunJob& job,
                            const std::string& camera_text, double hold_s) {
  const auto& l = r.loop;
  // The loop's figures; settle_ms_p50 stays null (it needs the target's truth: see `simulate`).
  nlohmann::json j = loop_summary_json(l);
  j["camera"] = camera_text;
  j["mode"] = job.mode;
  j["duration_s"] = job.duration_s;
  j["frames_expected"] = r.frames_expected;
  j["frames_complete"] = r.frames_complete;
  j["frames_incomplete"] = r.frames_incomplete;
  j["frames_missed"] = r.frames_missed;
  j["periods_skipped"] = r.periods_skipped;
  j["frames_too_late"] = r.frames_too_late;
  j["frames_received_pct"] =
      r.frames_expected > 0
          ? 100.0 * static_cast<double>(r.frames_complete) / static_cast<double>(r.frames_expected)
          : 0.0;
  j["frame_rate_fps"] = r.frame_rate_fps;
  j["packet_loss"] = job.packet_loss;
  j["exposure_to_command_us_p50"] = r.exposure_to_command.p50_us;
  j["exposure_to_command_us_p99"] = r.exposure_to_command.p99_us;
  j["exposure_to_command_us_max"] = r.exposure_to_command.max_us;
  j["processing_us_p50"] = r.processing.p50_us;
  j["processing_us_p99"] = r.processing.p99_us;
  j["processing_us_max"] = r.processing.max_us;
  j["deadline_misses"] = r.deadline_misses;
  j["stop_reason"] =
      r.stop_reason.empty() ? nlohmann::json(nullptr) : nlohmann::json(r.stop_reason);
  j["realtime_active"] = r.realtime.active;
  j["realtime_warnings"] = r.realtime.warnings;
  j["log_dropped"] = r.log_dropped;
  j["camera_stalls"] = r.camera_stalls;
  j["loop_stalls"] = r.loop_stalls;
  j["stalls_resumed"] = r.stalls_resumed;
  j["stall_ms_max"] = r.stall_ms_max;
  j["host_steal_pct"] =
      r.host_steal_pct ? nlohmann::json(*r.host_steal_pct) : nlohmann::json(nullptr);
  j["hold_brake_commands"] = r.hold_ticks;
  j["max_skipped_frames"] = kMaxSkippedFrames;
  j["hold_ms"] = 1e3 * hold_s;
  return j;
}

std::string log_csv(const runtime::RuntimeResult& r) {
  std::ostringstream s;
  s.precision(10);
  s << "t_s,true_x_um,true_y_um,measured_x_um,measured_y_um,reference_x_um,reference_y_um,"
       "velocity_x_um_s,velocity_y_um_s,force_x_n,force_y_n,detect_us,arrival_to_command_us,"
       "exposure_to_command_us,status\n";
  for (std::size_t i = 0; i < r.loop.frames.size(); ++i) {
    const auto& f = r.loop.frames[i];
    s << f.t_s << ',' << f.true_um.x << ',' << f.true_um.y << ',' << f.measured_um.x << ','
      << f.measured_um.y << ',' << f.reference_um.x << ',' << f.reference_um.y << ','
      << f.velocity_um_s.x << ',' << f.velocity_um_s.y << ',' << f.force_n.x << ',' << f.force_n.y
      << ',' << f.detect_us << ',' << r.arrival_to_command_us[i] << ','
      << r.exposure_to_command_us[i] << ',' << f.status << '\n';
  }
  return s.str();
}

Error write_plots(const runtime::RuntimeResult& r, const std::string& dir) {
  Error errors;
  using io::PlotSeries;
  const std::size_t n = r.loop.frames.size();
  const std::size_t step = std::max<std::size_t>(1, n / 20000);
  PlotSeries px{"true x", {}, {}}, mx{"measured x", {}, {}, PlotSeries::Style::kDashed};
  PlotSeries ex{"error x", {}, {}}, ey{"error y", {}, {}};
  PlotSeries la{"arrival → command", {}, {}}, le{"exposure → command", {}, {}};
  for (std::size_t i = 0; i < n; i += step) {
    const auto& f = r.loop.frames[i];
    // A brake command from the host clock (a camera stall) has no frame: no truth, no latency.
    if (std::isnan(r.arrival_to_command_us[i])) continue;
    if (r.truth_known && !std::isnan(f.true_um.x)) {
      px.x.push_back(f.t_s);
      px.y.push_back(f.true_um.x);
      ex.x.push_back(f.t_s);
      ex.y.push_back(f.reference_um.x - f.true_um.x);
      ey.x.push_back(f.t_s);
      ey.y.push_back(f.reference_um.y - f.true_um.y);
    }
    mx.x.push_back(f.t_s);
    mx.y.push_back(f.measured_um.x);
    la.x.push_back(f.t_s);
    la.y.push_back(r.arrival_to_command_us[i]);
    le.x.push_back(f.t_s);
    le.y.push_back(r.exposure_to_command_us[i]);
  }
  std::vector<io::PlotPanel> panels;
  panels.push_back({"position (µm)", r.truth_known ? std::vector{px, mx} : std::vector{mx}});
  if (r.truth_known) panels.push_back({"reference − true (µm)", {ex, ey}});
  panels.push_back({"latency (µs)", {la, le}});
  io::LinePlot time_plot{"real-time loop: position, tracking error, latency", "time (s)", panels};
  if (auto w = io::write_line_plot(dir + "/time.png", time_plot); !w) errors.merge(w.error());
  return errors;
}

// A table label padded to 36 columns on the terminal (UTF-8: µ and → are one column each).
std::string label(const char* text) {
  std::string s = text;
  std::size_t columns = 0;
  for (const char c : s) columns += (static_cast<unsigned char>(c) & 0xC0) != 0x80 ? 1 : 0;
  if (columns < 36) s.append(36 - columns, ' ');
  return s;
}

void print_table(const runtime::RuntimeResult& r, const nlohmann::json& j) {
  auto num = [&](const char* key) -> std::string {
    const auto& v = j[key];
    if (v.is_null()) return "n/a";
    if (v.is_number_integer()) return v.dump();  // counts in full (%.4g made 12345 "1.234e+04")
    // Four significant digits, but never an exponent: a latency of 14760 µs, not 1.476e+04.
    const double x = v.get<double>();
    char b[64];
    std::snprintf(b, sizeof b, std::abs(x) >= 1e4 ? "%.0f" : "%.4g", x);
    return b;
  };
  std::printf("\n  %-36s %s\n", "figure", "value");
  std::printf("  %s %s / %s (%s %%)\n", label("frames complete / expected").c_str(),
              num("frames_complete").c_str(), num("frames_expected").c_str(),
              num("frames_received_pct").c_str());
  std::printf("  %s %s + %s\n", label("frames incomplete + never arrived").c_str(),
              num("frames_incomplete").c_str(), num("frames_missed").c_str());
  std::printf("  %s %s / %s\n", label("periods skipped / frames too late").c_str(),
              num("periods_skipped").c_str(), num("frames_too_late").c_str());
  std::printf("  %s %s fps\n", label("frame rate").c_str(), num("frame_rate_fps").c_str());
  std::printf("  %s %s / %s / %s\n", label("arrival → command µs p50/p99/max").c_str(),
              num("loop_latency_us_p50").c_str(), num("loop_latency_us_p99").c_str(),
              num("loop_latency_us_max").c_str());
  std::printf("  %s %s / %s / %s\n", label("exposure → command µs p50/p99/max").c_str(),
              num("exposure_to_command_us_p50").c_str(), num("exposure_to_command_us_p99").c_str(),
              num("exposure_to_command_us_max").c_str());
  std::printf("  %s %s / %s\n", label("detect + encoder µs p50/p99").c_str(),
              num("detect_us_p50").c_str(), num("detect_us_p99").c_str());
  std::printf("  %s %s / %s\n", label("frames tracked / full detections").c_str(),
              num("tracked_frames").c_str(), num("full_detections").c_str());
  std::printf("  %s %s\n", label("deadline misses (> 1 frame period)").c_str(),
              num("deadline_misses").c_str());
  std::printf("  %s %s\n", label("encoder error µm RMS").c_str(),
              num("encoder_error_um_rms").c_str());
  std::printf("  %s %s / %s\n", label("tracking error µm RMS / max").c_str(),
              num("tracking_error_um_rms").c_str(), num("tracking_error_um_max").c_str());
  std::printf("  %s %s\n", label("velocity error % max").c_str(),
              num("feature_velocity_error_pct_max").c_str());
  std::printf("  %s %s (%s resumed, longest %s ms)\n", label("camera stalls: braked").c_str(),
              num("camera_stalls").c_str(), num("stalls_resumed").c_str(),
              num("stall_ms_max").c_str());
  std::printf("  %s %s\n", label("loop thread stalls (overslept)").c_str(),
              num("loop_stalls").c_str());
  std::printf("  %s %s\n", label("CPU time taken by the host (steal) %").c_str(),
              num("host_steal_pct").c_str());
  std::printf("  %s %s\n", label("faults").c_str(), num("faults").c_str());
  for (const auto& a : r.realtime.active) std::printf("  real-time: %s\n", a.c_str());
  if (!r.stop_reason.empty()) std::printf("  stop: %s\n", r.stop_reason.c_str());
  std::printf("\n");
}

// The frame source that --camera names: the virtual camera (and its stage, which the loop drives),
// a camera through Aravis, or image files.
struct Camera {
  std::unique_ptr<camera::VirtualCamera> virtual_camera;
  std::unique_ptr<camera::FrameSource> source;
  camera::AravisCamera* aravis = nullptr;  // the source, when Aravis streams it
  camera::AravisConfig aravis_config;
  sim::LiveStage* stage = nullptr;
  std::string text;  // for the summary
};

Expected<Camera> open_camera(const RunJob& job, const Config& config, int camera_cpu) {
  Camera c;
  const auto& cam = config.scene.camera;
  camera::AravisConfig& ac = c.aravis_config;
  ac.width_px = cam.width_px;
  ac.height_px = cam.height_px;
  ac.fps = cam.fps;
  ac.exposure_us = cam.exposure_s * 1e6;
  ac.packet_size_bytes = job.packet_size_bytes;
  ac.poll_s = job.poll_us * 1e-6;
  // The receiving thread above the loop (it must not be starved), the virtual camera at the loop's.
  if (job.realtime.fifo_priority > 0) {
    ac.stream_fifo_priority = std::min(99, job.realtime.fifo_priority + 1);
  }
  const auto take = [&c](std::unique_ptr<camera::AravisCamera> a) {
    c.aravis = a.get();
    c.source = std::move(a);
  };
  if (job.camera == "virtual") {
    camera::VirtualCameraConfig vc;
    vc.scene = config.scene;
    vc.stage = config.stage;
    vc.interface_address = job.interface_address;
    vc.packet_loss = job.packet_loss;
    vc.fifo_priority = job.realtime.fifo_priority;
    vc.cpu = camera_cpu;
    auto v = camera::VirtualCamera::create(vc);
    if (!v) return v.error();
    c.virtual_camera = std::move(*v);
    ac.id = c.virtual_camera->address();
    ac.offset_x_px = 0;
    ac.offset_y_px = 0;
    // Aravis 0.8's fake camera answers no packet resend request (GVCP PACKETRESEND is not among
    // its commands): none asked, and on loopback a frame's packets come together, so one that
    // misses a packet is given up 0.3 ms after, not held 1.5 periods for a resend.
    ac.packet_resend = false;
    ac.frame_retention_s = 3e-4;
    auto a = camera::AravisCamera::open(ac);
    if (!a) return a.error();
    c.text =
        "virtual (" + c.virtual_camera->device_id() + " on " + ac.id + "): " + (*a)->describe();
    take(std::move(*a));
    c.stage = &c.virtual_camera->stage();
  } else if (job.camera.rfind("aravis:", 0) == 0) {
    ac.id = job.camera.substr(7);
    auto a = camera::AravisCamera::open(ac);
    if (!a) return a.error();
    c.text = job.camera + ": " + (*a)->describe();
    take(std::move(*a));
  } else if (job.camera.rfind("files:", 0) == 0) {
    auto f = camera::FileSource::create(job.camera.substr(6), cam.fps);
    if (!f) return f.error();
    c.text = job.camera + " (" + std::to_string((*f)->size()) + " images)";
    c.source = std::move(*f);
  } else {
    return Error("--camera " + job.camera + ": must be virtual, aravis:ID or files:GLOB");
  }
  return c;
}

// The real-time settings of the camera's side (its threads, the loop's polling), into the run's.
void add_camera_realtime(const RunJob& job, const Camera& c, int camera_cpu,
                         runtime::RealtimeReport& report) {
  if (c.virtual_camera && c.virtual_camera->priority_refused()) {
    report.warnings.push_back("virtual camera thread: SCHED_FIFO or CPU refused");
  } else if (c.virtual_camera && job.realtime.fifo_priority > 0) {
    report.active.push_back(
        "virtual camera thread SCHED_FIFO priority " + std::to_string(job.realtime.fifo_priority) +
        (camera_cpu >= 0 ? ", on CPU " + std::to_string(camera_cpu) : std::string()));
  }
  const camera::AravisConfig& ac = c.aravis_config;
  if (c.aravis != nullptr) {
    if (auto w = c.aravis->stream_warning(); !w.empty()) {
      report.warnings.push_back(w);
    } else if (ac.stream_fifo_priority > 0) {
      report.active.push_back("Aravis receiving thread SCHED_FIFO priority " +
                              std::to_string(ac.stream_fifo_priority));
    }
    if (ac.poll_s > 0.0) {
      report.active.push_back("the loop polls for each frame from " +
                              std::to_string(static_cast<int>(job.poll_us)) +
                              " µs before it is due");
    }
  }
}

// summary.json, log.csv and the plots into DIR, each file whole or not at all.
Error write_report(const runtime::RuntimeResult& r, const nlohmann::json& summary,
                   const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return Error("--report " + dir + ": " + ec.message());
  Error errors;
  if (auto w = io::write_file_atomically(dir + "/summary.json", summary.dump(2) + "\n"); !w) {
    errors.merge(w.error());
  }
  if (auto w = io::write_file_atomically(dir + "/log.csv", log_csv(r)); !w) errors.merge(w.error());
  errors.merge(write_plots(r, dir));
  return errors;
}

}  // namespace

int run_loop_job(const RunJob& job) {
  const std::string cmd = job.command;
  auto config = load_config(job.config);
  if (!config) return report(cmd, config.error());
  runtime::RuntimeConfig rc;
  rc.loop.scene = config->scene;
  rc.loop.stage = config->stage;
  rc.loop.control = config->control;
  rc.loop.detector = config->detect;
  RunJob j2 = job;
  j2.mode = job.mode.empty() ? config->task.mode : job.mode;
  if (j2.mode != "stop-and-go" && j2.mode != "constant-velocity") {
    return report(cmd, Error("--mode " + j2.mode + ": must be stop-and-go or constant-velocity"));
  }
  if (job.packet_loss > 0.0 && job.camera != "virtual") {
    return report(cmd, Error("--packet-loss " + io::format_number(job.packet_loss) +
                             ": only the virtual camera can inject packet loss"));
  }
  rc.loop.mode = j2.mode == "stop-and-go" ? control::LoopMode::kStopAndGo
                                          : control::LoopMode::kConstantVelocity;
  rc.loop.velocity_um_s = config->task.velocity_um_s;
  rc.loop.duration_s = job.duration_s;
  // Lost or incomplete frames in a row before a controlled stop. The encoder predicts across them
  // with the commanded motion, its guard bounding the gap (about 12 frames at 1 kHz at constant
  // velocity with the default model error); at 1 % packet loss (8 packets a frame: ~8 % of frames
  // incomplete) 4 in a row come every ~3 s of streaming, 6 every ~1.5 h.
  rc.loop.max_skipped_frames = kMaxSkippedFrames;
  rc.duration_s = job.duration_s;
  rc.realtime = job.realtime;
  int camera_cpu = job.camera_cpu;
  if (const unsigned cpus = std::thread::hardware_concurrency();
      job.camera == "virtual" && job.pin && cpus >= 2 && rc.realtime.cpu < 0 && camera_cpu < 0) {
    camera_cpu = 0;
    rc.realtime.cpu = static_cast<int>(cpus) - 1;
  }

  auto camera = open_camera(job, *config, camera_cpu);
  if (!camera) return report(cmd, camera.error());
  Camera& c = *camera;
  if (c.aravis != nullptr && c.stage == nullptr) {
    std::fprintf(stderr,
                 "kiloservo %s: no stage drive is connected: the forces are computed and logged, "
                 "not applied\n",
                 cmd.c_str());
  }
  std::fprintf(stderr, "kiloservo %s: %s, %g s\n", cmd.c_str(), c.text.c_str(), job.duration_s);
  g_interrupted.store(false);
  auto previous = std::signal(SIGINT, on_sigint);
  auto result =
      runtime::run_runtime(rc, *c.source, c.stage, c.virtual_camera.get(), &g_interrupted);
  std::signal(SIGINT, previous);
  if (!result) return report(cmd, result.error());
  add_camera_realtime(job, c, camera_cpu, result->realtime);
  const std::uint64_t kicks = c.virtual_camera ? c.virtual_camera->kicks() : 0;
  const camera::AravisCamera::StreamStatistics stream_stats =
      c.aravis != nullptr ? c.aravis->stream_statistics()
                          : camera::AravisCamera::StreamStatistics{};
  c.aravis = nullptr;
  c.source.reset();
  c.virtual_camera.reset();
  for (const auto& w : result->realtime.warnings) {
    std::fprintf(stderr, "kiloservo %s: warning: %s\n", cmd.c_str(), w.c_str());
  }
  auto summary = summary_json(*result, j2, c.text, rc.hold_s);
  if (job.camera == "virtual") summary["virtual_camera_kicks"] = kicks;
  summary["packets_missing"] = stream_stats.missing_packets;
  summary["packets_resent"] = stream_stats.resent_packets;
  summary["packet_resend"] = c.aravis_config.packet_resend;
  if (!job.report.empty()) {
    if (Error e = write_report(*result, summary, job.report); !e.empty()) return report(cmd, e);
  }
  if (job.table) {
    print_table(*result, summary);
    if (!job.report.empty()) {
      std::printf("  report: %s/{summary.json,log.csv,time.png}\n\n", job.report.c_str());
    }
  } else {
    std::cout << summary.dump(2) << '\n';
  }
  if (!result->stop_reason.empty()) {
    std::fprintf(stderr, "kiloservo %s: %s\n", cmd.c_str(), result->stop_reason.c_str());
  }
  return 0;
}

void add_run_options(CLI::App* app, RunJob& job) {
  app->add_option("--config", job.config, "TOML file applied over the embedded default");
  app->add_option("--duration", job.duration_s, "seconds")->check(CLI::Range(1e-3, 86400.0));
  app->add_option("--report", job.report, "directory for summary.json, log.csv and plots");
  app->add_option("--mode", job.mode, "stop-and-go or constant-velocity (default: task.mode)");
  app->add_option("--packet-loss", job.packet_loss,
                  "virtual camera: probability that a GVSP packet is dropped")
      ->check(CLI::Range(0.0, 0.5));
  app->add_option("--packet-size", job.packet_size_bytes,
                  "GigE Vision packet size in bytes (0: the camera's)")
      ->check(CLI::Range(0, 65000));
  app->add_option("--interface", job.interface_address,
                  "virtual camera: the IPv4 address to serve on (127.0.0.1: loopback only)");
  app->add_option("--rt-priority", job.realtime.fifo_priority,
                  "SCHED_FIFO priority of the loop thread (0: off; default 50)")
      ->check(CLI::Range(0, 99));
  app->add_option("--cpu", job.realtime.cpu, "pin the loop thread to this CPU");
  app->add_flag("--lock-memory,!--no-lock-memory", job.realtime.lock_memory,
                "mlockall the process (default: on)");
  app->add_option("--poll-us", job.poll_us,
                  "poll for each frame from this many µs before it is due, instead of sleeping "
                  "until it arrives (0: off; default 150)")
      ->check(CLI::Range(0.0, 1000.0));
  app->add_option("--camera-cpu", job.camera_cpu,
                  "virtual camera: pin its thread (render + send) to this CPU");
  app->add_flag("!--no-pin", job.pin,
                "virtual camera: leave the loop and the camera's thread unpinned (default: CPU 0 "
                "for the camera, the last CPU for the loop)");
}

Command add_run_command(CLI::App& parent) {
  auto job = std::make_shared<RunJob>();
  job->command = "run";
  auto* app = parent.add_subcommand(
      "run",
      "the real-time loop on a camera: virtual (GigE Vision on loopback), aravis:ID or "
      "files:GLOB");
  app->add_option("--camera", job->camera, "virtual, aravis:ID or files:GLOB");
  add_run_options(app, *job);
  return {app, [job] { return run_loop_job(*job); }};
}

}  // namespace kiloservo::apps
