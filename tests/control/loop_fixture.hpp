// SPDX-License-Identifier: MIT
// A minimal sampled loop for the controller tests: the stage is sampled at each frame's time
// stamp, and the force computed from that sample is applied `delay_s` later (zero-order hold).
#pragma once

#include "kiloservo/core/vec2.hpp"
#include "kiloservo/sim/xy_stage.hpp"

namespace kiloservo::control::testing {

class DelayedLoop {
 public:
  DelayedLoop(sim::XyStage& stage, double frame_period_s, double delay_s)
      : stage_(stage), T_(frame_period_s), tau_(delay_s) {}
  // The sample of this frame (the stage's state now).
  [[nodiscard]] Vec2 position_um() const { return stage_.position_um(); }
  [[nodiscard]] Vec2 velocity_um_s() const { return stage_.velocity_um_s(); }
  // The force in effect before the first frame.
  void prime(Vec2 force_n) { last_ = force_n; }
  // Applies this frame's force after the delay and advances to the next frame.
  void advance(Vec2 force_n) {
    stage_.step(last_, tau_);
    stage_.step(force_n, T_ - tau_);
    last_ = force_n;
  }

 private:
  sim::XyStage& stage_;
  double T_, tau_;
  Vec2 last_{};
};

}  // namespace kiloservo::control::testing
