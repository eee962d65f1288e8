// SPDX-License-Identifier: MIT
#include "kiloservo/camera/frame_source.hpp"

#include <chrono>
#include <thread>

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

double FrameSource::now_s() const noexcept { return host_now_s(); }

void FrameSource::sleep_until_s(double t_s) noexcept {
  std::this_thread::sleep_until(std::chrono::steady_clock::time_point(
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(t_s))));
}

}  // namespace kiloservo::camera
