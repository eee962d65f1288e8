// SPDX-License-Identifier: MIT
// Config: the whole system's configuration, one TOML file, every field defaulted to DESIGN.md's
// default scene. load_config() applies a file over the embedded defaults (a file overrides only
// the keys it names) and validates the result; every violation is reported.
#pragma once

#include <string>

#include "kiloservo/control/control_config.hpp"
#include "kiloservo/core/expected.hpp"
#include "kiloservo/detect/feature_detector.hpp"
#include "kiloservo/sim/scene_config.hpp"
#include "kiloservo/sim/stage_config.hpp"

namespace kiloservo {

struct TaskConfig {
  std::string mode = "constant-velocity";  // or "stop-and-go"
  double velocity_um_s = 20000.0;          // constant-velocity speed along the row
};

struct Config {
  sim::SceneConfig scene;
  sim::StageConfig stage;
  TaskConfig task;
  control::ControlConfig control;
  detect::DetectorConfig detect;  // [detect]: the detector's gates and edge-fit's windows
};

// The embedded default; `path` empty means no file.
Expected<Config> load_config(const std::string& path = {});
// The same, from TOML text (`source` names it in messages): for tests and fuzzing.
Expected<Config> parse_config(std::string_view toml_text, std::string_view source);
// The complete config file with every field at its value in `config`.
std::string to_toml(Config& config);

}  // namespace kiloservo
