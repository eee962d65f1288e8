// SPDX-License-Identifier: MIT
#include "kiloservo/detect/detection_format.hpp"

#include <cmath>

#include <cstdio>
#include <nlohmann/json.hpp>

namespace kiloservo::detect {
namespace {

// A CSV cell: quoted only when it holds a comma, a quote or a line break.
std::string csv_cell(const std::string& text) {
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + '"';
}

}  // namespace

const char* to_string(Method method) noexcept {
  return method == Method::paper ? "paper" : "edge-fit";
}

const char* to_string(Polarity polarity) noexcept {
  switch (polarity) {
    case Polarity::bright:
      return "bright";
    case Polarity::dark:
      return "dark";
    case Polarity::automatic:
      return "automatic";
  }
  return "unknown";
}

std::string detections_csv(std::span<const ImageDetections> images) {
  std::string out = "image,index,x,y,width,height,quality\n";
  char line[160];
  for (const auto& image : images) {
    const std::string name = csv_cell(image.image);
    for (std::size_t i = 0; i < image.features.size(); ++i) {
      const Feature& f = image.features[i];
      std::snprintf(line, sizeof line, ",%zu,%.4f,%.4f,%d,%d,%.4f\n", i, f.centre_px.x,
                    f.centre_px.y, f.box.width, f.box.height, f.quality_px);
      out += name;
      out += line;
    }
  }
  return out;
}

// JSON has no NaN or infinity: null.
nlohmann::ordered_json finite_or_null(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json();
}

std::string detections_json(std::span<const ImageDetections> images, Method method) {
  nlohmann::ordered_json root;
  root["method"] = to_string(method);
  root["images"] = nlohmann::ordered_json::array();
  for (const auto& image : images) {
    nlohmann::ordered_json entry;
    entry["image"] = image.image;
    entry["status"] = to_string(image.status);
    entry["threshold"] = image.threshold;
    entry["polarity"] = to_string(image.polarity);
    entry["contrast_grey"] = image.contrast_grey;
    entry["separation"] = finite_or_null(image.separation);
    entry["shaded"] = image.shaded;
    entry["features"] = nlohmann::ordered_json::array();
    for (std::size_t i = 0; i < image.features.size(); ++i) {
      const Feature& f = image.features[i];
      nlohmann::ordered_json j;
      j["index"] = i;
      j["x"] = f.centre_px.x;
      j["y"] = f.centre_px.y;
      j["width"] = f.box.width;
      j["height"] = f.box.height;
      j["quality"] = f.quality_px;
      j["box"] = {{"x", f.box.x}, {"y", f.box.y}, {"width", f.box.width}, {"height", f.box.height}};
      j["width_px"] = f.width_px;
      j["height_px"] = f.height_px;
      j["orientation_deg"] = f.orientation_deg;
      j["blur_px"] = finite_or_null(f.blur_px);
      j["edge_points"] = f.point_count;
      entry["features"].push_back(std::move(j));
    }
    root["images"].push_back(std::move(entry));
  }
  return root.dump(2) + "\n";
}

}  // namespace kiloservo::detect
