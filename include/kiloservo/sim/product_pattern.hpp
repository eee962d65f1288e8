// SPDX-License-Identifier: MIT
// ProductPattern: the repetitive product — a rectangular lattice of rectangular features, with
// each feature's placement error and presence a pure function of its lattice index and the
// product seed, so the same product is seen from every stage position.
//
// Feature (i, j) has its nominal centre at (offset_x + i·pitch_x, offset_y + j·pitch_y) µm in
// product coordinates; jitter adds an independent Gaussian offset per axis. Allocates nothing.
#pragma once

#include <cstdint>

#include "kiloservo/core/vec2.hpp"
#include "kiloservo/sim/scene_config.hpp"

namespace kiloservo::sim {

struct LatticeIndex {
  std::int64_t i = 0;
  std::int64_t j = 0;
  friend constexpr bool operator==(LatticeIndex, LatticeIndex) = default;
};

class ProductPattern {
 public:
  explicit ProductPattern(const PatternConfig& config) noexcept : config_(config) {}

  [[nodiscard]] const PatternConfig& config() const noexcept { return config_; }
  [[nodiscard]] Vec2 half_size_um() const noexcept {
    return {0.5 * config_.feature_width_um, 0.5 * config_.feature_height_um};
  }
  [[nodiscard]] Vec2 nominal_centre_um(LatticeIndex k) const noexcept;
  // The feature's true centre: nominal plus its placement error.
  [[nodiscard]] Vec2 centre_um(LatticeIndex k) const noexcept;
  // False for a missing feature (a defect).
  [[nodiscard]] bool present(LatticeIndex k) const noexcept;

 private:
  PatternConfig config_;
};

}  // namespace kiloservo::sim
