// SPDX-License-Identifier: MIT
// Renders the default scene through the installed library and checks the truth it reports.
#include <cstdio>

#include "kiloservo/config.hpp"
#include "kiloservo/sim/camera_simulator.hpp"

int main() {
  auto config = kiloservo::load_config();
  if (!config) return 1;
  auto simulator = kiloservo::sim::CameraSimulator::create(config->scene);
  if (!simulator) return 1;
  kiloservo::Image image(simulator->width(), simulator->height());
  simulator->render({0.0, 0.0}, {0.0, 0.0}, 0, image.view());
  std::printf("kiloservo consumer: %zu complete features in the default scene\n",
              simulator->truth().size());
  return simulator->truth().size() == 16 ? 0 : 1;
}
