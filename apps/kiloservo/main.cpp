// SPDX-License-Identifier: MIT
#include <cstdio>
#include <iostream>
#include <vector>

#include "command.hpp"

namespace kiloservo::apps {

int report(const std::string& command, const Error& error) {
  for (const auto& message : error.messages()) {
    std::cerr << "kiloservo " << command << ": " << message << '\n';
  }
  return kExitBadInput;
}

}  // namespace kiloservo::apps

int main(int argc, char** argv) {
  using namespace kiloservo::apps;
  CLI::App app{"kiloservo: direct visual servoing at 1 kHz on repetitive product patterns"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "kiloservo 0.1.0");
  const std::vector<Command> commands = {
      add_config_command(app),   add_plan_command(app),      add_render_command(app),
      add_detect_command(app),   add_calibrate_command(app), add_encode_command(app),
      add_simulate_command(app), add_camera_command(app),    add_run_command(app),
      add_demo_command(app),
  };
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::string message = e.what();
    for (char& c : message) {
      if (c == '\n') c = ' ';
    }
    std::cerr << "kiloservo: " << message << " (see kiloservo --help)\n";
    return kExitBadInput;
  }
  for (const auto& command : commands) {
    if (command.app->parsed()) {
      try {
        return command.run();
      } catch (const std::exception& e) {  // a bug, not bad input: say so plainly
        std::cerr << "kiloservo " << command.app->get_name() << ": internal error: " << e.what()
                  << '\n';
        return 1;
      }
    }
  }
  return kExitBadInput;
}
