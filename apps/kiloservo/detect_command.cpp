// SPDX-License-Identifier: MIT
// kiloservo detect IMAGE... [--method paper|edge-fit] [--format csv|json] [--overlay OUT.png]
//                           [--repeat N] [--config F]
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>

#include "command.hpp"
#include "kiloservo/config.hpp"
#include "kiloservo/detect/detection_format.hpp"
#include "kiloservo/detect/feature_detector.hpp"
#include "kiloservo/detect/overlay.hpp"
#include "kiloservo/io/image_file.hpp"

namespace kiloservo::apps {
namespace {

struct DetectOptions {
  std::vector<std::string> images;
  std::string method = "edge-fit";
  std::string format = "csv";
  std::string polarity = "auto";
  std::string overlay;
  int repeat = 1;
  std::string config;
};

int run_detect(const DetectOptions& o) {
  Error errors;
  if (o.repeat < 1) {
    errors.add("--repeat " + std::to_string(o.repeat) + ": must be at least 1");
  }
  if (!o.overlay.empty() && o.images.size() != 1) {
    errors.add("--overlay " + o.overlay + ": needs exactly one image, got " +
               std::to_string(o.images.size()));
  }
  auto loaded = load_config(o.config);
  if (!loaded) return report("detect", loaded.error());
  detect::DetectorConfig config = loaded->detect;
  config.method = o.method == "paper" ? detect::Method::paper : detect::Method::edge_fit;
  config.polarity = o.polarity == "bright" ? detect::Polarity::bright
                    : o.polarity == "dark" ? detect::Polarity::dark
                                           : detect::Polarity::automatic;
  // Every image is read and checked before any is processed: one bad file, one clear message.
  std::vector<Image> images;
  for (const auto& path : o.images) {
    auto image = io::read_image(path);
    if (!image) {
      errors.merge(image.error());
      continue;
    }
    if (image->width() < 3 || image->height() < 3) {
      errors.add(path + ": " + std::to_string(image->width()) + " x " +
                 std::to_string(image->height()) + " px: must be at least 3 x 3 px");
      continue;
    }
    images.push_back(std::move(*image));
  }
  if (!errors.empty()) return report("detect", errors);

  int max_w = 0;
  int max_h = 0;
  for (const auto& image : images) {
    max_w = std::max(max_w, image.width());
    max_h = std::max(max_h, image.height());
  }
  detect::DetectorWorkspace workspace(config, max_w, max_h);
  std::vector<detect::ImageDetections> results;
  for (std::size_t i = 0; i < images.size(); ++i) {
    detect::DetectStatus status = detect::DetectStatus::ok;
    for (int r = 0; r < o.repeat; ++r) status = detect::detect(images[i].view(), config, workspace);
    if (status != detect::DetectStatus::ok) {
      std::cerr << "kiloservo detect: " << o.images[i] << ": " << detect::to_string(status) << '\n';
    }
    if (workspace.failed_fits() > 0) {
      std::cerr << "kiloservo detect: " << o.images[i] << ": " << workspace.failed_fits()
                << " blob(s) passed the size gates but their edges could not be fitted (too "
                   "short, too close to the image border or a neighbour for the edge windows, "
                   "or not straight within "
                << config.max_quality_px << " px): not reported\n";
    }
    const detect::OtsuResult& otsu = workspace.otsu();
    if (status == detect::DetectStatus::ok && !detect::enough_contrast(otsu, config) &&
        !workspace.shaded()) {
      char line[200];
      std::snprintf(
          line, sizeof line,
          "no features: Otsu's two grey classes are %.1f grey apart, %.2f times their spread "
          "(features need %.1f grey and %.2f times)",
          otsu.contrast(), otsu.separation(), config.min_contrast_grey, config.min_separation);
      std::cerr << "kiloservo detect: " << o.images[i] << ": " << line << '\n';
    }
    results.push_back({o.images[i],
                       status,
                       workspace.threshold(),
                       workspace.polarity_used(),
                       {workspace.features().begin(), workspace.features().end()},
                       otsu.contrast(),
                       otsu.separation(),
                       workspace.shaded()});
    if (!o.overlay.empty()) {
      const Image overlay = detect::draw_overlay(
          images[i].view(), workspace.threshold(), workspace.polarity_used(), workspace.features(),
          workspace.edge_points(), 4, workspace.shaded() ? &workspace.shading() : nullptr);
      if (auto written = io::write_image(o.overlay, overlay.view()); !written) {
        return report("detect", written.error());
      }
    }
  }
  std::cout << (o.format == "json" ? detect::detections_json(results, config.method)
                                   : detect::detections_csv(results));
  return 0;
}

}  // namespace

Command add_detect_command(CLI::App& parent) {
  auto* app = parent.add_subcommand(
      "detect", "sub-pixel centres of the complete features in each image (PGM or PNG)");
  auto o = std::make_shared<DetectOptions>();
  app->add_option("images", o->images, "images, PGM or PNG")->required();
  app->add_option("--method", o->method, "paper (section 3.2 as written) or edge-fit")
      ->check(CLI::IsMember({"paper", "edge-fit"}))
      ->capture_default_str();
  app->add_option("--format", o->format, "csv or json")
      ->check(CLI::IsMember({"csv", "json"}))
      ->capture_default_str();
  app->add_option("--polarity", o->polarity, "bright, dark or auto")
      ->check(CLI::IsMember({"bright", "dark", "auto"}))
      ->capture_default_str();
  app->add_option("--overlay", o->overlay,
                  "write a picture of the thresholded image, boxes, edge points and centres");
  app->add_option("--repeat", o->repeat, "process each image N times (for timing)")
      ->capture_default_str();
  app->add_option("--config", o->config, "TOML file applied over the embedded default ([detect])");
  return {app, [o] { return run_detect(*o); }};
}

}  // namespace kiloservo::apps
