// SPDX-License-Identifier: MIT
// AllocationCounter: counts calls of the global operator new on this thread while alive.
//
// Linked into a test binary, it replaces operator new/delete, so a test proves that a per-frame
// call allocates nothing:
//   AllocationCounter counter;
//   simulator.render(...);
//   EXPECT_EQ(counter.count(), 0);
#pragma once

#include <cstddef>

namespace kiloservo::testing {

class AllocationCounter {
 public:
  AllocationCounter() noexcept;
  ~AllocationCounter();
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;
  [[nodiscard]] std::size_t count() const noexcept;

 private:
  std::size_t start_;
};

}  // namespace kiloservo::testing
