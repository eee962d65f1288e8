// SPDX-License-Identifier: MIT
// SpscRing: a fixed-capacity, lock-free, single-producer single-consumer ring buffer — the loop
// thread pushes its per-frame records and a logging thread pops them; the loop's force commands
// reach the simulated drive (sim/live_stage.hpp) through one.
//
// Real-time contract: push() and pop() are wait-free, noexcept and allocate nothing (the storage
// is allocated at construction). A full ring refuses the push (the caller counts the drop).
#pragma once

#include <atomic>
#include <cstddef>
#include <memory>
#include <new>

namespace kiloservo {

template <typename T>
class SpscRing {
 public:
  // Capacity: rounded up to a power of two, at least 2.
  explicit SpscRing(std::size_t capacity) {
    std::size_t c = 2;
    while (c < capacity) c *= 2;
    mask_ = c - 1;
    slots_ = std::make_unique<T[]>(c);
  }

  // Producer only.
  bool push(const T& value) noexcept {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    if (head - tail_cache_ > mask_) {
      tail_cache_ = tail_.load(std::memory_order_acquire);
      if (head - tail_cache_ > mask_) return false;
    }
    slots_[head & mask_] = value;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  // Consumer only.
  bool pop(T& out) noexcept {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_cache_) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (tail == head_cache_) return false;
    }
    out = slots_[tail & mask_];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  [[nodiscard]] std::size_t capacity() const noexcept { return mask_ + 1; }

 private:
  static constexpr std::size_t kLine = 64;
  std::unique_ptr<T[]> slots_;
  std::size_t mask_ = 0;
  alignas(kLine) std::atomic<std::size_t> head_{0};
  std::size_t tail_cache_ = 0;  // producer's view of tail_
  alignas(kLine) std::atomic<std::size_t> tail_{0};
  std::size_t head_cache_ = 0;  // consumer's view of head_
};

}  // namespace kiloservo
