// SPDX-License-Identifier: MIT
// Reading a run's records in the runtime tests: where the frames ended and the brake began, and
// the records before an early end.
#pragma once

#include <cmath>
#include <cstdio>
#include <cstring>

#include "kiloservo/runtime/runtime.hpp"

namespace kiloservo::runtime::testing {

// The record of the last frame (the last with a latency: the others are commands without one),
// and the first brake command after it: past the periods skipped on time after it (predicted,
// servoing on). first_brake == the records' count: none.
struct BrakeAfterFrames {
  std::size_t last_frame = 0;
  std::size_t first_brake = 0;
};

inline BrakeAfterFrames brake_after_frames(const RuntimeResult& r) {
  const auto& frames = r.loop.frames;
  BrakeAfterFrames b;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (!std::isnan(r.arrival_to_command_us[i])) b.last_frame = i;
  }
  b.first_brake = b.last_frame + 1;
  while (b.first_brake < frames.size() &&
         std::strcmp(frames[b.first_brake].status, "skipped") == 0) {
    ++b.first_brake;
  }
  return b;
}

// Whether every record from `first` on is a brake command (a hold, or the stop's).
inline bool only_brakes_from(const RuntimeResult& r, std::size_t first) {
  for (std::size_t i = first; i < r.loop.frames.size(); ++i) {
    const char* s = r.loop.frames[i].status;
    if (std::strcmp(s, "hold") != 0 && std::strcmp(s, "camera-lost") != 0) return false;
  }
  return true;
}

// The records before a run's end, for a run that ended early: what the loop did with each period
// (a frame stepped, skipped, a brake tick) and how late the frames came.
inline void print_trail(const RuntimeResult& r) {
  std::printf("periods skipped %llu, frames too late %llu, loop stalls %llu, camera stalls %llu\n",
              static_cast<unsigned long long>(r.periods_skipped),
              static_cast<unsigned long long>(r.frames_too_late),
              static_cast<unsigned long long>(r.loop_stalls),
              static_cast<unsigned long long>(r.camera_stalls));
  const auto& f = r.loop.frames;
  for (std::size_t i = f.size() > 24 ? f.size() - 24 : 0; i < f.size(); ++i) {
    std::printf("  t %.6f s %-20s exposure -> command %7.1f us, arrival -> command %7.1f us\n",
                f[i].t_s, f[i].status, r.exposure_to_command_us[i], r.arrival_to_command_us[i]);
  }
}

}  // namespace kiloservo::runtime::testing
