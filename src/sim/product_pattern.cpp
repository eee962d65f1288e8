// SPDX-License-Identifier: MIT
#include "kiloservo/sim/product_pattern.hpp"

#include <cmath>

#include "kiloservo/core/random.hpp"

namespace kiloservo::sim {
namespace {

std::uint64_t feature_hash(std::uint64_t seed, LatticeIndex k, std::uint64_t salt) noexcept {
  return mix64(seed ^ mix64(static_cast<std::uint64_t>(k.i) ^
                            mix64(static_cast<std::uint64_t>(k.j) ^ salt)));
}

}  // namespace

Vec2 ProductPattern::nominal_centre_um(LatticeIndex k) const noexcept {
  return {config_.offset_x_um + static_cast<double>(k.i) * config_.pitch_x_um,
          config_.offset_y_um + static_cast<double>(k.j) * config_.pitch_y_um};
}

Vec2 ProductPattern::centre_um(LatticeIndex k) const noexcept {
  Vec2 c = nominal_centre_um(k);
  if (config_.placement_jitter_um > 0.0) {
    Xoshiro256pp rng(feature_hash(config_.seed, k, 0x4a49545445520000ULL));
    const NormalSampler normal;
    c.x += config_.placement_jitter_um * normal(rng);
    c.y += config_.placement_jitter_um * normal(rng);
  }
  return c;
}

bool ProductPattern::present(LatticeIndex k) const noexcept {
  if (config_.missing_fraction <= 0.0) return true;
  const std::uint64_t h = feature_hash(config_.seed, k, 0x4d495353494e4700ULL);
  return static_cast<double>(h >> 11) * 0x1.0p-53 >= config_.missing_fraction;
}

}  // namespace kiloservo::sim
