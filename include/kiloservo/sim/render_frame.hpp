// SPDX-License-Identifier: MIT
// render_frame(): one frame of a scene with its truth, and the truth as CSV — what
// `kiloservo render` does, as a library call (set-up code: it allocates and validates).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/image.hpp"
#include "kiloservo/sim/camera_simulator.hpp"
#include "kiloservo/sim/scene_config.hpp"

namespace kiloservo::sim {

struct FrameRequest {
  Vec2 stage_um;                  // stage position at mid-exposure
  Vec2 velocity_um_s;             // stage velocity (motion blur)
  std::uint64_t frame_index = 0;  // noise stream
};

struct RenderedFrame {
  Image image;
  std::vector<FeatureTruth> truth;
};

Expected<RenderedFrame> render_frame(const SceneConfig& scene, const FrameRequest& request);

// "x,y" header, then one line per complete feature with the exact centre in px (round-trip digits).
std::string truth_csv(std::span<const FeatureTruth> truth);

}  // namespace kiloservo::sim
