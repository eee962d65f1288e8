// SPDX-License-Identifier: MIT
// The kiloservo command line: each subcommand is a file apps/kiloservo/<name>_command.cpp that
// declares its flags and calls one library function. Subcommands register here.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <string>

#include "kiloservo/core/expected.hpp"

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

}  // namespace kiloservo::apps
