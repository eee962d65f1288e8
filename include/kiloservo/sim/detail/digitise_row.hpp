// SPDX-License-Identifier: MIT
// The row kernel of CameraSimulator::digitise(): each pixel's coverage to its 8-bit grey level,
// with shading, read and shot noise and rounding (camera_simulator.hpp has the model).
//
// Uniform pixels (coverage within kUniformCoverage of 0 or 1, no shading) take their level from
// the substrate's or the interior's LevelSampler; the others compute
//   v = grey + σ(grey)·Z + ½,  grey = (background + contrast·c)·shade,  σ² = read² + grey·shot,
// Z from NormalSampler::from_bits, and truncate v clamped to [0, 255].
//
// Two builds of one definition: digitise_row_portable(), and on x86-64 digitise_row_avx2()
// (eight pixels a step; gathers for the tables; no FMA, so every float operation rounds as in the
// portable build). Both give the same bytes and draw the same tail deviates from `rng`, in pixel
// order. digitise_row() takes the AVX2 build when the CPU has it (checked once).
//
// Real-time contract: noexcept, no allocation, time linear in the row.
#pragma once

#include <cstdint>

#include "kiloservo/core/random.hpp"
#include "kiloservo/sim/detail/level_sampler.hpp"

namespace kiloservo::sim::detail {

// Coverage within this of 0 or 1 (float rounding in the profiles' tails) is a uniform pixel.
inline constexpr float kUniformCoverage = 1e-7F;

struct DigitiseRow {
  float background = 0.0F;
  float contrast = 0.0F;  // feature - background
  float read = 0.0F;      // read noise σ (grey)
  float read2 = 0.0F;     // read²
  float shot = 0.0F;      // 1 / electrons per grey (0: no shot noise)
  const LevelSampler* substrate = nullptr;
  const LevelSampler* interior = nullptr;
  const NormalSampler* normal = nullptr;
};

// One row of `width` pixels: coverage `cov`, shading `shade` (null: none), one random word per
// pixel in `bits`; tails draw from `rng`.
void digitise_row(const DigitiseRow& p, const float* cov, const float* shade,
                  const std::uint32_t* bits, int width, Xoshiro256pp& rng,
                  std::uint8_t* dst) noexcept;

void digitise_row_portable(const DigitiseRow& p, const float* cov, const float* shade,
                           const std::uint32_t* bits, int width, Xoshiro256pp& rng,
                           std::uint8_t* dst) noexcept;

// False where the AVX2 build is absent (not x86-64) or the CPU lacks AVX2.
bool avx2_available() noexcept;
// Only when avx2_available().
void digitise_row_avx2(const DigitiseRow& p, const float* cov, const float* shade,
                       const std::uint32_t* bits, int width, Xoshiro256pp& rng,
                       std::uint8_t* dst) noexcept;

}  // namespace kiloservo::sim::detail
