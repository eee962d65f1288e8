// SPDX-License-Identifier: MIT
#include "kiloservo/camera/frame_source.hpp"

#include <chrono>

namespace kiloservo::camera {

const char* to_string(FrameStatus status) noexcept {
  switch (status) {
    case FrameStatus::kOk:
      return "ok";
    case FrameStatus::kIncomplete:
      return "incomplete";
    case FrameStatus::kTimeout:
      return "timeout";
    case FrameStatus::kClosed:
      return "closed";
  }
  return "unknown";
}

double host_now_s() noexcept {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace kiloservo::camera
