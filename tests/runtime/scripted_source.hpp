// SPDX-License-Identifier: MIT
// What the tests' scripted frame sources share: nothing to release or stop, no counters, a
// frame period (1 kHz unless given). Each writes its own next() and, if it keeps time, start().
#pragma once

#include "kiloservo/camera/frame_source.hpp"

namespace kiloservo::runtime::testing {

class ScriptedSource : public camera::FrameSource {
 public:
  explicit ScriptedSource(double period_s = 1e-3) : period_s_(period_s) {}
  Expected<void> start() override { return {}; }
  void release() noexcept override {}
  void stop() noexcept override {}
  [[nodiscard]] camera::SourceCounters counters() const noexcept override { return {}; }
  [[nodiscard]] double frame_period_s() const noexcept override { return period_s_; }

 private:
  double period_s_;
};

}  // namespace kiloservo::runtime::testing
