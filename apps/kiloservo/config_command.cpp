// SPDX-License-Identifier: MIT
// kiloservo config [--config F]: prints the complete config (the embedded default, or F applied
// over it), so a user can see and copy every key.
#include <iostream>
#include <memory>

#include "command.hpp"
#include "kiloservo/config.hpp"

namespace kiloservo::apps {

Command add_config_command(CLI::App& parent) {
  auto* app =
      parent.add_subcommand("config", "print the complete configuration (defaults or --config F)");
  auto path = std::make_shared<std::string>();
  app->add_option("--config", *path, "TOML file applied over the embedded default");
  return {app, [path] {
            auto config = load_config(*path);
            if (!config) return report("config", config.error());
            std::cout << to_toml(*config);
            return 0;
          }};
}

}  // namespace kiloservo::apps
