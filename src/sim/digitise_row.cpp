// SPDX-License-Identifier: MIT
#include "kiloservo/sim/detail/digitise_row.hpp"

#include <algorithm>
#include <cmath>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define KILOSERVO_AVX2_BUILD 1
#include <immintrin.h>
#endif

namespace kiloservo::sim::detail {
namespace {

inline std::uint8_t pixel(const DigitiseRow& p, float c, const float* shade, int x, std::uint32_t u,
                          Xoshiro256pp& rng) noexcept {
  if (shade == nullptr && c <= kUniformCoverage) return (*p.substrate)(u);
  if (shade == nullptr && c >= 1.0F - kUniformCoverage) return (*p.interior)(u);
  float grey = p.background + p.contrast * c;
  if (shade != nullptr) grey *= shade[x];
  const float sigma = p.shot > 0.0F ? std::sqrt(p.read2 + std::max(grey, 0.0F) * p.shot) : p.read;
  // Round half up and clamp to [0, 255] (converting a non-negative float truncates).
  const float v = grey + sigma * p.normal->from_bits(rng, u) + 0.5F;
  return static_cast<std::uint8_t>(std::min(std::max(v, 0.0F), 255.0F));
}

}  // namespace

void digitise_row_portable(const DigitiseRow& p, const float* cov, const float* shade,
                           const std::uint32_t* bits, int width, Xoshiro256pp& rng,
                           std::uint8_t* dst) noexcept {
  for (int x = 0; x < width; ++x) dst[x] = pixel(p, cov[x], shade, x, bits[x], rng);
}

#ifdef KILOSERVO_AVX2_BUILD

bool avx2_available() noexcept {
  static const bool available = __builtin_cpu_supports("avx2") != 0;
  return available;
}

// The levels of `sampler` into the lanes of `mask`; returns the lanes whose cell straddles.
__attribute__((target("avx2"))) inline int take_levels(const LevelSampler* sampler,
                                                       __m256i cell_index, __m256 mask,
                                                       __m256i& level) noexcept {
  const __m256i cells = _mm256_and_si256(
      _mm256_i32gather_epi32(reinterpret_cast<const int*>(sampler->cells()), cell_index, 2),
      _mm256_set1_epi32(0xFFFF));
  const __m256i value = _mm256_and_si256(cells, _mm256_set1_epi32(0xFF));
  level = _mm256_castps_si256(
      _mm256_blendv_ps(_mm256_castsi256_ps(level), _mm256_castsi256_ps(value), mask));
  const __m256i flag = _mm256_set1_epi32(LevelSampler::kStraddles);
  const __m256i straddling = _mm256_cmpeq_epi32(_mm256_and_si256(cells, flag), flag);
  return _mm256_movemask_ps(_mm256_castsi256_ps(straddling));
}

__attribute__((target("avx2"))) void digitise_row_avx2(const DigitiseRow& p, const float* cov,
                                                       const float* shade,
                                                       const std::uint32_t* bits, int width,
                                                       Xoshiro256pp& rng,
                                                       std::uint8_t* dst) noexcept {
  const __m256 background = _mm256_set1_ps(p.background);
  const __m256 contrast = _mm256_set1_ps(p.contrast);
  const __m256 read = _mm256_set1_ps(p.read);
  const __m256 read2 = _mm256_set1_ps(p.read2);
  const __m256 shot = _mm256_set1_ps(p.shot);
  const __m256 zero = _mm256_setzero_ps();
  const __m256 half = _mm256_set1_ps(0.5F);
  const __m256 top = _mm256_set1_ps(255.0F);
  const __m256 low_edge = _mm256_set1_ps(kUniformCoverage);
  const __m256 high_edge = _mm256_set1_ps(1.0F - kUniformCoverage);
  const __m256 scale = _mm256_set1_ps(0x1.0p-20F);
  const __m256 offset = _mm256_set1_ps(0x1.0p-21F);
  const __m256i mantissa = _mm256_set1_epi32((1 << (32 - NormalSampler::kBinBits)) - 1);
  const __m256i last_bin = _mm256_set1_epi32(static_cast<int>(NormalSampler::kBins - 1));
  const auto* table = reinterpret_cast<const float*>(p.normal->bins());
  const bool shot_noise = p.shot > 0.0F;
  int x = 0;
  for (; x + 8 <= width; x += 8) {
    const __m256 c = _mm256_loadu_ps(cov + x);
    const __m256i u = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(bits + x));
    // Which lanes are uniform (substrate, interior) and which general.
    __m256 is_substrate = zero;
    __m256 is_interior = zero;
    int substrate = 0;
    int interior = 0;
    if (shade == nullptr) {
      is_substrate = _mm256_cmp_ps(c, low_edge, _CMP_LE_OQ);
      is_interior = _mm256_cmp_ps(c, high_edge, _CMP_GE_OQ);
      substrate = _mm256_movemask_ps(is_substrate);
      interior = _mm256_movemask_ps(is_interior);
    }
    const int general = 0xFF & ~(substrate | interior);
    int resolve = 0;  // lanes pixel() must redo: tails, straddling cells
    __m256i level = _mm256_setzero_si256();
    if (general != 0) {
      // The general pixel, as pixel() computes it (in every lane; the uniform ones are replaced).
      __m256 grey = _mm256_add_ps(background, _mm256_mul_ps(contrast, c));
      if (shade != nullptr) grey = _mm256_mul_ps(grey, _mm256_loadu_ps(shade + x));
      const __m256 sigma =
          shot_noise
              ? _mm256_sqrt_ps(_mm256_add_ps(read2, _mm256_mul_ps(_mm256_max_ps(grey, zero), shot)))
              : read;
      const __m256i bin = _mm256_srli_epi32(u, 32 - NormalSampler::kBinBits);
      const __m256 inside = _mm256_add_ps(
          _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_and_si256(u, mantissa)), scale), offset);
      const __m256 q = _mm256_i32gather_ps(table, bin, 8);
      const __m256 dq = _mm256_i32gather_ps(table + 1, bin, 8);
      const __m256 z = _mm256_add_ps(q, _mm256_mul_ps(dq, inside));
      __m256 v = _mm256_add_ps(_mm256_add_ps(grey, _mm256_mul_ps(sigma, z)), half);
      v = _mm256_min_ps(_mm256_max_ps(v, zero), top);
      level = _mm256_cvttps_epi32(v);
      const __m256i tail = _mm256_or_si256(_mm256_cmpeq_epi32(bin, _mm256_setzero_si256()),
                                           _mm256_cmpeq_epi32(bin, last_bin));
      resolve |= _mm256_movemask_ps(_mm256_castsi256_ps(tail)) & general;
    }
    if ((substrate | interior) != 0) {
      const __m256i cell_index = _mm256_srli_epi32(u, LevelSampler::kCellBits);
      if (substrate != 0) {
        resolve |= take_levels(p.substrate, cell_index, is_substrate, level) & substrate;
      }
      if (interior != 0) {
        resolve |= take_levels(p.interior, cell_index, is_interior, level) & interior;
      }
    }
    if (resolve != 0) {
      alignas(32) std::int32_t lanes[8];
      _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), level);
      for (int k = 0; k < 8; ++k) {
        if (resolve & (1 << k)) lanes[k] = pixel(p, cov[x + k], shade, x + k, bits[x + k], rng);
      }
      level = _mm256_load_si256(reinterpret_cast<const __m256i*>(lanes));
    }
    const __m128i words =
        _mm_packus_epi32(_mm256_castsi256_si128(level), _mm256_extracti128_si256(level, 1));
    _mm_storel_epi64(reinterpret_cast<__m128i*>(dst + x), _mm_packus_epi16(words, words));
  }
  for (; x < width; ++x) dst[x] = pixel(p, cov[x], shade, x, bits[x], rng);
}

#else

bool avx2_available() noexcept { return false; }

void digitise_row_avx2(const DigitiseRow& p, const float* cov, const float* shade,
                       const std::uint32_t* bits, int width, Xoshiro256pp& rng,
                       std::uint8_t* dst) noexcept {
  digitise_row_portable(p, cov, shade, bits, width, rng, dst);
}

#endif

void digitise_row(const DigitiseRow& p, const float* cov, const float* shade,
                  const std::uint32_t* bits, int width, Xoshiro256pp& rng,
                  std::uint8_t* dst) noexcept {
  if (avx2_available()) {
    digitise_row_avx2(p, cov, shade, bits, width, rng, dst);
  } else {
    digitise_row_portable(p, cov, shade, bits, width, rng, dst);
  }
}

}  // namespace kiloservo::sim::detail
