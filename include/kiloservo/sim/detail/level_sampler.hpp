// SPDX-License-Identifier: MIT
// LevelSampler: the 8-bit grey level of a pixel whose noise-free level μ is known exactly — the
// substrate or a feature's interior, without vignetting — drawn straight from its discrete law.
//
// The renderer's output is quantise(μ + σ·Z) = floor(μ + σZ + ½) clamped to [0, 255], Z standard
// normal, so P(out ≤ k) = Φ((k + ½ − μ)/σ) for k < 255. The sampler returns the least k with
// u < 2³²·P(out ≤ k) for 32 uniform bits u: exact up to the rounding of those thresholds to
// integers (2⁻³²), better than the bin approximation of NormalSampler::from_bits. A table over
// the top 12 bits gives k directly wherever its cell of u lies within one level, and the start
// of a short scan over the thresholds where a cell straddles one (at most 256 steps, a few in
// practice; 1 in ~300 draws for σ = 2).
//
// σ = 0 gives the deterministic quantise(μ).
//
// Real-time contract: the constructor builds the tables (fixed size, no allocation); operator()
// is noexcept, allocates nothing and takes bounded time.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

namespace kiloservo::sim::detail {

class LevelSampler {
 public:
  LevelSampler() noexcept : LevelSampler(0.0, 0.0) {}

  LevelSampler(double mean, double sigma) noexcept {
    constexpr double kTwo32 = 4294967296.0;
    for (int k = 0; k < 255; ++k) {
      const double at = k + 0.5 - mean;
      double p = at > 0.0 ? 1.0 : 0.0;  // σ = 0: out ≤ k iff μ < k + ½
      if (sigma > 0.0) p = 0.5 * std::erfc(-at / (sigma * std::sqrt(2.0)));
      threshold_[static_cast<std::size_t>(k)] =
          static_cast<std::uint64_t>(std::min(std::ceil(p * kTwo32), kTwo32));
    }
    threshold_[255] = std::uint64_t{1} << 32;
    int low = 0;  // the level is nondecreasing in u: each cell's scan starts at the last one's
    for (std::uint32_t c = 0; c < kCells; ++c) {
      const std::uint64_t first = std::uint64_t{c} << kCellBits;
      const std::uint64_t last = first + (std::uint64_t{1} << kCellBits) - 1;
      low = level(first, low);
      const int high = level(last, low);
      cell_[c] = static_cast<std::uint16_t>(low | (low == high ? 0 : kStraddles));
    }
  }

  static constexpr int kCellBits = 20;
  static constexpr std::uint32_t kCells = 1U << (32 - kCellBits);
  static constexpr std::uint16_t kStraddles = 0x100;

  // The cell table, for vector code: cells()[u >> kCellBits] is the level (low byte), with
  // kStraddles set when operator() must resolve it. One padding entry follows the last cell,
  // so a 32-bit gather at any cell stays inside the table.
  [[nodiscard]] const std::uint16_t* cells() const noexcept { return cell_.data(); }

  std::uint8_t operator()(std::uint32_t u) const noexcept {
    const std::uint16_t cell = cell_[u >> kCellBits];
    int k = cell & 0xFF;
    if (cell & kStraddles) k = level(u, k);
    return static_cast<std::uint8_t>(k);
  }

 private:
  // The least k >= from with u < threshold[k] (threshold[255] = 2³² ends every scan).
  [[nodiscard]] int level(std::uint64_t u, int from) const noexcept {
    int k = from;
    while (u >= threshold_[static_cast<std::size_t>(k)]) ++k;
    return k;
  }

  std::array<std::uint64_t, 256> threshold_{};    // 2³²·P(out ≤ k)
  std::array<std::uint16_t, kCells + 1> cell_{};  // level, | kStraddles when the cell holds two
};

}  // namespace kiloservo::sim::detail
