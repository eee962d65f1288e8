// SPDX-License-Identifier: MIT
// kiloservo encode [--calib CALIB.toml] [--pitch-um PX PY] [--fps HZ] [--config F] IMAGE...
// The first image is the origin; prints image,x_um,y_um,status per image.
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <utility>

#include "command.hpp"
#include "kiloservo/calib/calibration_file.hpp"
#include "kiloservo/config.hpp"
#include "kiloservo/encoder/frame_encoder.hpp"
#include "kiloservo/io/config_schema.hpp"
#include "kiloservo/io/image_file.hpp"

namespace kiloservo::apps {
namespace {

struct EncodeOptions {
  std::string calib;
  std::optional<std::pair<double, double>> pitch_um;
  double fps = 0.0;  // 0: the default scene's
  std::string config;
  std::vector<std::string> images;
};

int run_encode(const EncodeOptions& o) {
  Error errors;
  const auto loaded = load_config(o.config);
  if (!loaded) return report("encode", loaded.error());
  const Config& defaults = *loaded;
  std::vector<Image> images;
  for (const auto& path : o.images) {
    auto image = io::read_image(path);
    if (!image) {
      errors.merge(image.error());
      continue;
    }
    if (!images.empty() &&
        (image->width() != images[0].width() || image->height() != images[0].height())) {
      errors.add(path + ": " + std::to_string(image->width()) + " x " +
                 std::to_string(image->height()) + " px: every image must have the size of " +
                 o.images[0] + " (" + std::to_string(images[0].width()) + " x " +
                 std::to_string(images[0].height()) + ")");
      continue;
    }
    images.push_back(std::move(*image));
  }
  const double fps = o.fps > 0 ? o.fps : defaults.scene.camera.fps;
  if (o.fps < 0 || !std::isfinite(o.fps)) {
    errors.add("--fps " + io::format_number(o.fps) + ": must be > 0");
  }
  // The camera: the calibration file's, or the default scene's for this image size.
  calib::CameraParams params = sim::camera_params(defaults.scene.camera);
  encoder::FrameEncoderConfig config;
  config.tracking.detector = defaults.detect;
  config.encoder.pitch_x_um = defaults.scene.pattern.pitch_x_um;
  config.encoder.pitch_y_um = defaults.scene.pattern.pitch_y_um;
  if (!o.calib.empty()) {
    auto calibration = calib::read_calibration(o.calib);
    if (!calibration) {
      errors.merge(calibration.error());
    } else {
      params = calibration->params;
      if (calibration->pitch_x_um > 0) config.encoder.pitch_x_um = calibration->pitch_x_um;
      if (calibration->pitch_y_um > 0) config.encoder.pitch_y_um = calibration->pitch_y_um;
      if (!images.empty() && (calibration->image_width_px != images[0].width() ||
                              calibration->image_height_px != images[0].height())) {
        errors.add(
            o.calib +
            ": image_width_px x image_height_px = " + std::to_string(calibration->image_width_px) +
            " x " + std::to_string(calibration->image_height_px) + ": must match the images (" +
            std::to_string(images[0].width()) + " x " + std::to_string(images[0].height()) + ")");
      }
    }
  } else if (!images.empty()) {
    params.principal_point_px = {0.5 * (images[0].width() - 1), 0.5 * (images[0].height() - 1)};
    params.distortion_radius_px =
        calib::TelecentricCamera::diagonal_radius_px(images[0].width(), images[0].height());
  }
  if (o.pitch_um) {
    config.encoder.pitch_x_um = o.pitch_um->first;
    config.encoder.pitch_y_um = o.pitch_um->second;
  }
  auto camera = calib::TelecentricCamera::create(params);
  if (!camera) errors.merge(camera.error());
  errors.merge(encoder::validate(config.encoder));
  if (!errors.empty()) return report("encode", errors);
  auto frame_encoder =
      encoder::FrameEncoder::create(config, *camera, images[0].width(), images[0].height());
  if (!frame_encoder) return report("encode", frame_encoder.error());

  std::string out = "image,x_um,y_um,status\n";
  char line[128];
  for (std::size_t k = 0; k < images.size(); ++k) {
    const auto status = frame_encoder->step(images[k].view(), static_cast<double>(k) / fps);
    const Vec2 p = frame_encoder->encoder().output().position_um;
    std::snprintf(line, sizeof line, ",%.4f,%.4f,%s\n", p.x, p.y, encoder::to_string(status));
    out += o.images[k];
    out += line;
  }
  std::cout << out;
  return 0;
}

}  // namespace

Command add_encode_command(CLI::App& parent) {
  auto* app = parent.add_subcommand(
      "encode", "stage position from an image sequence (the first image is the origin)");
  auto o = std::make_shared<EncodeOptions>();
  app->add_option("--calib", o->calib, "calibration file from kiloservo calibrate");
  app->add_option("--pitch-um", o->pitch_um,
                  "the pattern's pitch along x and y, µm (PX PY or PX,PY)")
      ->delimiter(',');
  app->add_option("--fps", o->fps, "frame rate: frame k is at k / fps s (default: the scene's)");
  app->add_option("--config", o->config,
                  "TOML file applied over the embedded default (its scene without --calib, "
                  "[detect])");
  app->add_option("images", o->images,
                  "the sequence, PGM or PNG, one size; it should start slower than 0.45 pitch per "
                  "frame")
      ->required();
  return {app, [o] { return run_encode(*o); }};
}

}  // namespace kiloservo::apps
