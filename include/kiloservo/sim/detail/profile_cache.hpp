// SPDX-License-Identifier: MIT
// ProfileCache: the 1-D coverage profiles of one frame, each computed once.
//
// On an axis-aligned lattice every feature of a row has the same y profile and every feature of
// a column the same x profile (the same centre, half size, travel and pixel range, bit for bit),
// so a frame of R rows and C columns needs R + C profiles instead of 2·R·C. A profile is looked
// up by that key; a miss takes a free slot (the caller computes into it), and when every slot is
// taken (placement jitter makes every key distinct) the last slot is reused without caching.
//
// Real-time contract: the slots are allocated at construction; clear() and find() are noexcept
// and allocate nothing.
#pragma once

#include <cstddef>
#include <vector>

namespace kiloservo::sim::detail {

struct ProfileKey {
  double centre = 0.0;
  double half = 0.0;
  double motion = 0.0;
  int from = 0;
  int to = -1;
  bool operator==(const ProfileKey&) const = default;
};

class ProfileCache {
 public:
  // `slots` profiles of `length` pixels each (at least one slot).
  ProfileCache(std::size_t slots, std::size_t length)
      : length_(length), keys_(slots < 1 ? 1 : slots), values_(keys_.size() * length) {}

  // Forget the last frame's profiles.
  void clear() noexcept { used_ = 0; }

  struct Slot {
    float* values;  // indexed by pixel, valid over [key.from, key.to]
    bool fresh;     // true: not yet computed, the caller fills it
  };

  Slot find(const ProfileKey& key) noexcept {
    for (std::size_t i = 0; i < used_; ++i) {
      if (keys_[i] == key) return {values_.data() + i * length_, false};
    }
    const std::size_t last = keys_.size() - 1;
    const std::size_t slot = used_ < last ? used_++ : last;  // the last slot is never cached
    keys_[slot] = key;
    return {values_.data() + slot * length_, true};
  }

 private:
  std::size_t length_;
  std::size_t used_ = 0;
  std::vector<ProfileKey> keys_;
  std::vector<float> values_;
};

}  // namespace kiloservo::sim::detail
