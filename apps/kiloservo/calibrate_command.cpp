// SPDX-License-Identifier: MIT
// kiloservo calibrate --pitch-um PX PY IMAGE... [--out CALIB.toml] [--config F]
#include <iostream>
#include <memory>
#include <utility>

#include "command.hpp"
#include "kiloservo/calib/calibration_file.hpp"
#include "kiloservo/calib/pattern_calibration.hpp"
#include "kiloservo/config.hpp"
#include "kiloservo/io/image_file.hpp"

namespace kiloservo::apps {
namespace {

struct CalibrateOptions {
  std::pair<double, double> pitch_um{0.0, 0.0};
  std::vector<std::string> images;
  std::string out;
  std::string config;
};

int run_calibrate(const CalibrateOptions& o) {
  auto config = load_config(o.config);
  if (!config) return report("calibrate", config.error());
  Error errors;
  calib::CalibrationOptions options;
  options.pitch_x_um = o.pitch_um.first;
  options.pitch_y_um = o.pitch_um.second;
  const Error invalid = calib::validate(options);
  for (const auto& m : invalid.messages()) errors.add("--pitch-um: " + m);
  std::vector<Image> images;
  for (const auto& path : o.images) {
    auto image = io::read_image(path);
    if (!image) {
      errors.merge(image.error());
      continue;
    }
    images.push_back(std::move(*image));
  }
  if (!errors.empty()) return report("calibrate", errors);
  std::vector<ConstGrayView> views;
  for (const auto& image : images) views.push_back(image.view());
  auto result = calib::calibrate_images(views, o.images, options, config->detect);
  if (!result) return report("calibrate", result.error());
  for (const auto& w : result->warnings) std::cerr << "kiloservo calibrate: warning: " << w << '\n';
  const auto calibration = calib::to_calibration(*result, images[0].width(), images[0].height(),
                                                 options.pitch_x_um, options.pitch_y_um);
  if (!o.out.empty()) {
    if (auto written = calib::write_calibration(o.out, calibration, &*result); !written) {
      return report("calibrate", written.error());
    }
  }
  std::cout << calib::calibration_toml(calibration, &*result);
  return 0;
}

}  // namespace

Command add_calibrate_command(CLI::App& parent) {
  auto* app = parent.add_subcommand(
      "calibrate", "camera model (scale, rotation, skew, distortion) from images of the pattern");
  auto o = std::make_shared<CalibrateOptions>();
  app->add_option("--pitch-um", o->pitch_um,
                  "the pattern's pitch along x and y, µm (PX PY or PX,PY)")
      ->delimiter(',')
      ->required();
  app->add_option("images", o->images, "images of the pattern (PGM or PNG), one size")->required();
  app->add_option("--out", o->out, "write the calibration file (TOML) here");
  app->add_option("--config", o->config, "TOML file applied over the embedded default ([detect])");
  return {app, [o] { return run_calibrate(*o); }};
}

}  // namespace kiloservo::apps
