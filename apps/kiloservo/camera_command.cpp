// SPDX-License-Identifier: MIT
// kiloservo camera --virtual [--config F] [--interface ADDR] [--serial S] [--packet-loss R]
//                  [--duration S]
// Serves the rendered scene as a GigE Vision camera (camera/virtual_camera.hpp) until Ctrl-C or
// the duration: any GigE Vision client (arv-viewer-0.8, `kiloservo run --camera aravis:ID`) can
// stream from it. Without a controller in this process its stage stays at rest.
#include <chrono>
#include <csignal>
#include <cstdio>
#include <thread>

#include "command.hpp"
#include "kiloservo/camera/virtual_camera.hpp"
#include "kiloservo/config.hpp"

namespace kiloservo::apps {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int /*signal*/) { g_stop.store(true); }

struct CameraOptions {
  bool is_virtual = false;
  std::string config;
  std::string interface_address = "127.0.0.1";
  std::string serial = "KS0001";
  double packet_loss = 0.0;
  double duration_s = 0.0;
};

int run_camera(const CameraOptions& o) {
  if (!o.is_virtual) {
    return report("camera", Error("--virtual: required (the only camera this command serves)"));
  }
  auto config = load_config(o.config);
  if (!config) return report("camera", config.error());
  camera::VirtualCameraConfig vc;
  vc.scene = config->scene;
  vc.stage = config->stage;
  vc.interface_address = o.interface_address;
  vc.serial = o.serial;
  vc.packet_loss = o.packet_loss;
  auto cam = camera::VirtualCamera::create(vc);
  if (!cam) return report("camera", cam.error());
  std::printf("serving %s on %s (%d×%d Mono8, up to %g fps); Ctrl-C ends\n",
              (*cam)->device_id().c_str(), o.interface_address.c_str(), vc.scene.camera.width_px,
              vc.scene.camera.height_px, vc.scene.camera.fps);
  std::fflush(stdout);
  g_stop.store(false);
  auto previous_int = std::signal(SIGINT, on_signal);
  auto previous_term = std::signal(SIGTERM, on_signal);
  const auto t0 = std::chrono::steady_clock::now();
  while (!g_stop.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (o.duration_s > 0.0 &&
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() >=
            o.duration_s) {
      break;
    }
  }
  std::signal(SIGINT, previous_int);
  std::signal(SIGTERM, previous_term);
  std::printf("served %llu frames\n", static_cast<unsigned long long>((*cam)->frames_rendered()));
  return 0;
}

}  // namespace

Command add_camera_command(CLI::App& parent) {
  auto o = std::make_shared<CameraOptions>();
  auto* app = parent.add_subcommand(
      "camera", "serve the rendered scene as a GigE Vision camera (loopback by default)");
  app->add_flag("--virtual", o->is_virtual, "the virtual camera (rendered scene)");
  app->add_option("--config", o->config, "TOML file applied over the embedded default");
  app->add_option("--interface", o->interface_address,
                  "IPv4 address to serve on (127.0.0.1: loopback only)");
  app->add_option("--serial", o->serial, "serial number (device id Aravis-Fake-SERIAL)");
  app->add_option("--packet-loss", o->packet_loss, "probability that a GVSP packet is dropped")
      ->check(CLI::Range(0.0, 0.5));
  app->add_option("--duration", o->duration_s, "seconds to serve (0: until Ctrl-C)")
      ->check(CLI::Range(0.0, 86400.0));
  return {app, [o] { return run_camera(*o); }};
}

}  // namespace kiloservo::apps
