// SPDX-License-Identifier: MIT
// Seeded, fast, reproducible random numbers for the simulators and the property tests.
//
// Xoshiro256pp is xoshiro256++ (Blackman & Vigna), seeded through SplitMix64 so that any 64-bit
// seed, and any pair (seed, stream) such as (scene seed, frame index), gives an independent
// stream. NormalSampler draws standard normal deviates with the ziggurat method (Marsaglia &
// Tsang, 128 layers; layer index and mantissa taken from disjoint bits). Both allocate nothing,
// and the same seed gives the same numbers on every platform (no std:: distributions, whose
// output is implementation-defined).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace kiloservo {

// SplitMix64 finaliser: a bijective mix of 64 bits.
constexpr std::uint64_t mix64(std::uint64_t z) noexcept {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

class Xoshiro256pp {
 public:
  explicit Xoshiro256pp(std::uint64_t seed, std::uint64_t stream = 0) noexcept {
    reseed(seed, stream);
  }

  void reseed(std::uint64_t seed, std::uint64_t stream = 0) noexcept {
    std::uint64_t z = seed ^ mix64(stream ^ 0x6a09e667f3bcc909ULL);
    for (auto& word : s_) {
      z += 0x9e3779b97f4a7c15ULL;
      word = mix64(z);
    }
  }

  std::uint64_t operator()() noexcept {
    const std::uint64_t result = rotl(s_[0] + s_[3], 23) + s_[0];
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  // Uniform in [0, 1) with 53 random bits.
  double uniform() noexcept { return static_cast<double>((*this)() >> 11) * 0x1.0p-53; }
  // Uniform in [lo, hi).
  double uniform(double lo, double hi) noexcept { return lo + (hi - lo) * uniform(); }

 private:
  static constexpr std::uint64_t rotl(std::uint64_t x, int k) noexcept {
    return (x << k) | (x >> (64 - k));
  }
  std::array<std::uint64_t, 4> s_{};
};

// Four xoshiro256++ lanes stepped together (GCC/Clang vector extensions: two SSE2 registers on
// x86-64, NEON on AArch64, scalar elsewhere), seeded from one Xoshiro256pp: 32-bit words in bulk,
// eight per step, with no serial dependency from one word to the next.
class Xoshiro256ppx4 {
 public:
  explicit Xoshiro256ppx4(Xoshiro256pp& seeder) noexcept;
  // n words; a final partial step's unused words are discarded.
  void fill(std::uint32_t* out, std::size_t n) noexcept;

 private:
  std::uint64_t s_[4][4]{};  // [word][lane]
};

// Standard normal deviates. operator() uses the ziggurat method (exact). from_bits() is for bulk
// noise (a camera frame's pixels, the bits from a Xoshiro256ppx4): inverse-CDF sampling on 4096
// equal-probability bins, one deviate per 32-bit word — each bin's probability is exact, the
// density inside a bin is taken as flat (a Kolmogorov distance below 1e-5), and the two outer bins
// (|x| > 3.37) draw from the exact Gaussian tail. The tables are built once per process, at the
// first construction.
class NormalSampler {
 public:
  static constexpr int kBinBits = 12;
  static constexpr std::uint32_t kBins = 1U << kBinBits;
  struct Tables {
    std::array<double, 128> k{};             // ziggurat: acceptance bound of each layer, × 2^31
    std::array<std::uint32_t, 128> k_int{};  // the same, as an integer for the fast test
    std::array<double, 128> w{};             // layer width, × 2^-31
    std::array<double, 128> f{};             // density at the layer's edge
    struct Bin {
      float q;   // inverse CDF at the bin's lower edge: Φ⁻¹(k / kBins)
      float dq;  // to the upper edge: q[k + 1] - q[k]
    };
    std::array<Bin, kBins> bins{};  // one load per deviate
  };

  NormalSampler() noexcept : t_(&tables()) {}

  double operator()(Xoshiro256pp& rng) const noexcept {
    const std::uint64_t bits = rng();
    const std::size_t layer = bits & 127U;
    return draw(rng, static_cast<std::int32_t>(static_cast<std::uint32_t>(bits >> 32)), layer);
  }

  // from_bits()' table, for vector code: bin k covers [Φ⁻¹(k/kBins), Φ⁻¹((k+1)/kBins)).
  [[nodiscard]] const Tables::Bin* bins() const noexcept { return t_->bins.data(); }

  // The deviate of 32 uniform bits: the top 12 choose the bin, the other 20
  // the place inside it; the two outer bins draw their exact tail from `rng`.
  float from_bits(Xoshiro256pp& rng, std::uint32_t u) const noexcept {
    const std::uint32_t bin = u >> (32 - kBinBits);
    const float inside =
        static_cast<float>(u & ((1U << (32 - kBinBits)) - 1U)) * 0x1.0p-20F + 0x1.0p-21F;
    if (bin - 1U < kBins - 2U) return t_->bins[bin].q + t_->bins[bin].dq * inside;
    return tail(rng, bin == 0);
  }

 private:
  double draw(Xoshiro256pp& rng, std::int32_t hz, std::size_t layer) const noexcept {
    const auto magnitude = static_cast<std::uint32_t>(hz < 0 ? -static_cast<std::int64_t>(hz) : hz);
    if (magnitude < t_->k_int[layer]) return static_cast<double>(hz) * t_->w[layer];
    return edge(rng, hz, layer);
  }
  static const Tables& tables() noexcept;
  double edge(Xoshiro256pp& rng, std::int32_t hz, std::size_t layer) const noexcept;
  float tail(Xoshiro256pp& rng, bool negative) const noexcept;
  const Tables* t_;
};

}  // namespace kiloservo
