// SPDX-License-Identifier: MIT
#include "kiloservo/sim/render_frame.hpp"

#include <charconv>
#include <cmath>

namespace kiloservo::sim {

Expected<RenderedFrame> render_frame(const SceneConfig& scene, const FrameRequest& request) {
  Error errors;
  for (auto [name, value] :
       {std::pair{"stage x", request.stage_um.x}, std::pair{"stage y", request.stage_um.y},
        std::pair{"velocity x", request.velocity_um_s.x},
        std::pair{"velocity y", request.velocity_um_s.y}}) {
    if (!std::isfinite(value) || std::abs(value) > 1e9) {
      errors.add(std::string(name) + " = " + io::format_number(value) +
                 ": must be finite and within ±1e9 µm");
    }
  }
  if (!errors.empty()) return errors;
  auto simulator = CameraSimulator::create(scene);
  if (!simulator) return simulator.error();
  RenderedFrame frame{Image(simulator->width(), simulator->height()), {}};
  simulator->render(request.stage_um, request.velocity_um_s, request.frame_index,
                    frame.image.view());
  frame.truth.assign(simulator->truth().begin(), simulator->truth().end());
  return frame;
}

std::string truth_csv(std::span<const FeatureTruth> truth) {
  std::string out = "x,y\n";
  char buffer[64];
  for (const auto& t : truth) {
    auto r = std::to_chars(buffer, buffer + sizeof buffer, t.centre_px.x);
    out.append(buffer, r.ptr);
    out += ',';
    r = std::to_chars(buffer, buffer + sizeof buffer, t.centre_px.y);
    out.append(buffer, r.ptr);
    out += '\n';
  }
  return out;
}

}  // namespace kiloservo::sim
