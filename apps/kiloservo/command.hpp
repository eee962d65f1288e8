// SPDX-License-Identifier: MIT
// The kiloservo command line: each subcommand is a file apps/kiloservo/<name>_command.cpp that
// declares its flags and calls one library function. Subcommands register here.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <string>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/runtime/realtime.hpp"

namespace kiloservo::apps {

// Exit status for bad input (DESIGN.md): a one-line message per violation on stderr.
inline constexpr int kExitBadInput = 2;

// Prints every message of `error` to stderr, prefixed "kiloservo <command>: ", and returns 2.
int report(const std::string& command, const Error& error);

struct Command {
  CLI::App* app;
  std::function<int()> run;
};

Command add_config_command(CLI::App& parent);
Command add_plan_command(CLI::App& parent);
Command add_render_command(CLI::App& parent);
Command add_detect_command(CLI::App& parent);
Command add_calibrate_command(CLI::App& parent);
Command add_encode_command(CLI::App& parent);
Command add_simulate_command(CLI::App& parent);
Command add_camera_command(CLI::App& parent);
Command add_run_command(CLI::App& parent);
Command add_demo_command(CLI::App& parent);

// The job of `kiloservo run`, also `kiloservo demo`'s (run_command.cpp).
struct RunJob {
  std::string command = "run";  // for messages
  std::string camera = "virtual";
  std::string config;
  std::string mode;
  double duration_s = 10.0;
  std::string report;
  double packet_loss = 0.0;
  int packet_size_bytes = 8192;  // jumbo frames, as GigE Vision cameras like the GE680 take
  std::string interface_address = "127.0.0.1";
  // A 1 kHz loop on a shared machine needs the real-time scheduler and memory that is not paged
  // out: asked for by default, each refusal a warning (--rt-priority 0, --no-lock-memory: off).
  runtime::RealtimeSettings realtime{50, -1, true};
  // The loop polls for each frame from this long before it is due rather than sleeping until it
  // arrives: a thread's wake-up costs tens of µs on a host without a real-time kernel.
  double poll_us = 150.0;
  int camera_cpu = -1;  // virtual camera: its thread's CPU
  // Virtual camera, no CPU given, two or more CPUs: the camera's thread (it stands for the
  // camera's own hardware) on CPU 0, the loop on the last one (--no-pin: neither).
  bool pin = true;
  bool table = false;  // a summary table instead of the JSON
};
int run_loop_job(const RunJob& job);
void add_run_options(CLI::App* app, RunJob& job);

}  // namespace kiloservo::apps
