// SPDX-License-Identifier: MIT
#include "kiloservo/config.hpp"

#include "kiloservo/io/image_file.hpp"

namespace kiloservo {
namespace {

io::ConfigSchema schema_for(Config& config) {
  io::ConfigSchema schema;
  sim::bind(schema, config.scene);
  sim::bind(schema, config.stage);
  control::bind(schema, config.control);
  detect::bind(schema, config.detect);
  schema.add("task.mode", &config.task.mode, {"constant-velocity", "stop-and-go"}, "servoing task");
  schema.add("task.velocity_um_s", &config.task.velocity_um_s, io::Bounds{0, 1e6, true},
             "constant-velocity speed, µm/s");
  return schema;
}

}  // namespace

Expected<Config> parse_config(std::string_view toml_text, std::string_view source) {
  Config config;
  auto schema = schema_for(config);
  if (auto applied = schema.apply(toml_text, source); !applied) return applied.error();
  Error errors = sim::validate(config.scene);
  errors.merge(sim::validate(config.stage));
  errors.merge(control::validate(config.control, 1.0 / config.scene.camera.fps,
                                 config.scene.camera.exposure_s));
  // The detector's bounds are the schema's; its rules across keys are checked here.
  errors.merge(detect::validate(config.detect));
  if (!errors.empty()) {
    Error named;
    for (const auto& m : errors.messages()) named.add(std::string(source) + ": " + m);
    return named;
  }
  return config;
}

Expected<Config> load_config(const std::string& path) {
  if (path.empty()) return parse_config("", "default config");
  auto bytes = io::read_file_bytes(path);
  if (!bytes) return bytes.error();
  return parse_config({reinterpret_cast<const char*>(bytes->data()), bytes->size()}, path);
}

std::string to_toml(Config& config) { return schema_for(config).to_toml(); }

}  // namespace kiloservo
