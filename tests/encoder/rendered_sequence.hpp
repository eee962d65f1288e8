// SPDX-License-Identifier: MIT
// A moving stage rendered frame by frame (sim::CameraSimulator, motion blur of the scene's
// exposure), with the exact stage position at each frame's mid-exposure as the truth.
#pragma once

#include <functional>
#include <vector>

#include "kiloservo/core/image.hpp"
#include "kiloservo/core/vec2.hpp"
#include "kiloservo/sim/camera_simulator.hpp"

namespace kiloservo::testing {

struct StageSample {
  Vec2 position_um;
  Vec2 velocity_um_s;
};

// Renders frame k at time k / fps into `image` and returns the truth.
class RenderedSequence {
 public:
  RenderedSequence(sim::CameraSimulator& simulator, std::function<StageSample(double)> motion)
      : simulator_(simulator),
        motion_(std::move(motion)),
        image_(simulator.width(), simulator.height()) {}

  StageSample render(std::uint64_t k) {
    const double t = time(k);
    const StageSample s = motion_(t);
    (void)simulator_.render(s.position_um, s.velocity_um_s, k, image_.view());
    return s;
  }
  [[nodiscard]] double time(std::uint64_t k) const {
    return static_cast<double>(k) / simulator_.scene().camera.fps;
  }
  [[nodiscard]] const Image& image() const { return image_; }

 private:
  sim::CameraSimulator& simulator_;
  std::function<StageSample(double)> motion_;
  Image image_;
};

inline std::function<StageSample(double)> constant_velocity(Vec2 start_um, Vec2 velocity_um_s) {
  return [=](double t) { return StageSample{start_um + t * velocity_um_s, velocity_um_s}; };
}

}  // namespace kiloservo::testing
