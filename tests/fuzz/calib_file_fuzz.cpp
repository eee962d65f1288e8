// SPDX-License-Identifier: MIT
// libFuzzer target: the calibration file reader, then the camera it yields through both mappings.
// Nothing may crash, hang or trip a sanitizer; an error is a fine answer.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "kiloservo/calib/calibration_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto calibration = kiloservo::calib::parse_calibration(text, "fuzz.toml");
  if (!calibration) return 0;
  auto camera = kiloservo::calib::TelecentricCamera::create(calibration->params);
  if (!camera) return 0;
  const kiloservo::Vec2 corner{static_cast<double>(calibration->image_width_px - 1),
                               static_cast<double>(calibration->image_height_px - 1)};
  volatile double sink = camera->to_image(camera->to_product(corner)).x;
  (void)sink;
  return 0;
}
