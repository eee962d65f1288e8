// SPDX-License-Identifier: MIT
// kiloservo render [--config F] [--x-um X --y-um Y] [--vx-um-s VX --vy-um-s VY] [--frame N]
//                  --out IMG.{pgm,png} [--truth TRUTH.csv]
#include <iostream>
#include <memory>
#include <optional>

#include "command.hpp"
#include "kiloservo/config.hpp"
#include "kiloservo/io/atomic_file.hpp"
#include "kiloservo/io/image_file.hpp"
#include "kiloservo/sim/render_frame.hpp"

namespace kiloservo::apps {
namespace {

struct RenderOptions {
  std::string config;
  sim::FrameRequest request;
  std::string out;
  std::string truth;
};

int run_render(const RenderOptions& o) {
  auto config = load_config(o.config);
  if (!config) return report("render", config.error());
  auto frame = sim::render_frame(config->scene, o.request);
  if (!frame) return report("render", frame.error());
  // Both outputs or neither: the truth file is committed only after the image is written.
  std::optional<io::AtomicFile> truth_file;
  if (!o.truth.empty()) {
    auto file = io::AtomicFile::create(o.truth);
    if (!file) return report("render", file.error());
    const std::string csv = sim::truth_csv(frame->truth);
    std::fwrite(csv.data(), 1, csv.size(), file->stream());
    truth_file.emplace(std::move(*file));
  }
  const std::string comment = "kiloservo render: stage " + io::format_number(o.request.stage_um.x) +
                              ", " + io::format_number(o.request.stage_um.y) + " um";
  if (auto written = io::write_image(o.out, frame->image.view(), comment); !written) {
    return report("render", written.error());
  }
  if (truth_file) {
    if (auto committed = truth_file->commit(); !committed)
      return report("render", committed.error());
  }
  std::cout << "kiloservo render: wrote " << o.out << " (" << frame->image.width() << " x "
            << frame->image.height() << " px, " << frame->truth.size() << " complete features)";
  if (!o.truth.empty()) std::cout << " and " << o.truth;
  std::cout << '\n';
  return 0;
}

}  // namespace

Command add_render_command(CLI::App& parent) {
  auto* app = parent.add_subcommand(
      "render", "render the scene as the camera sees it, with the exact feature centres");
  auto o = std::make_shared<RenderOptions>();
  app->add_option("--config", o->config, "TOML file applied over the embedded default scene");
  app->add_option("--x-um", o->request.stage_um.x, "stage x position at mid-exposure, µm");
  app->add_option("--y-um", o->request.stage_um.y, "stage y position at mid-exposure, µm");
  app->add_option("--vx-um-s", o->request.velocity_um_s.x, "stage x velocity (motion blur), µm/s");
  app->add_option("--vy-um-s", o->request.velocity_um_s.y, "stage y velocity (motion blur), µm/s");
  app->add_option("--frame", o->request.frame_index, "frame index: selects the noise realisation");
  app->add_option("--out", o->out, "output image, .pgm or .png")->required();
  app->add_option("--truth", o->truth,
                  "output CSV of the exact centres (x,y) of the complete features");
  return {app, [o] { return run_render(*o); }};
}

}  // namespace kiloservo::apps
