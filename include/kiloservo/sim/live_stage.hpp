// SPDX-License-Identifier: MIT
#pragma once

#include <array>
#include <cstddef>
#include <limits>
#include <mutex>
#include <optional>

#include "kiloservo/core/vec2.hpp"
#include "kiloservo/sim/stage_config.hpp"
#include "kiloservo/sim/xy_stage.hpp"

namespace kiloservo::sim {

// The simulated stage on a clock of the caller's (the host's steady clock in the virtual camera),
// shared by the renderer and the controller. Its drive applies each force command from the time
// the command names: now, or later, as a drive that latches its commands at a fixed delay after
// the exposure (the loop's design delay) does. Each call integrates the stage up to its time.
// Thread-safe (a mutex held for the integration only); allocation-free after construction.
class LiveStage {
 public:
  explicit LiveStage(const StageConfig& config);
  // At rest at the origin, its clock starting at `t_s` (host steady clock).
  void reset(double t_s) noexcept;
  // `force_n` from `t_s` on (host steady clock; a time already past: from now), each axis's for
  // `for_s` at most (then none: a brake that ends where it stops the stage, whenever the next
  // command comes). Commands take effect in the order given; a later one never acts before an
  // earlier one.
  void command(Vec2 force_n, double t_s,
               Vec2 for_s = {std::numeric_limits<double>::infinity(),
                             std::numeric_limits<double>::infinity()}) noexcept;
  // Integrates up to `t_s`; the state then.
  void state(double t_s, Vec2& position_um, Vec2& velocity_um_s, Vec2& acceleration_um_s2) noexcept;

 private:
  void advance(double t_s) noexcept;
  void integrate_to(double t_s) noexcept;
  struct Pending {
    Vec2 force_n;
    double t_s = 0.0;
    Vec2 for_s;
  };
  void take(const Pending& command) noexcept;
  static constexpr std::size_t kPending = 8;
  std::optional<XyStage> stage_;
  std::mutex mutex_;
  Vec2 force_n_;
  Vec2 until_s_;  // per axis, when the force in effect ends
  double t_s_ = 0.0;
  std::array<Pending, kPending> pending_{};  // commands not yet acting, in time order
  std::size_t n_pending_ = 0;
};

}  // namespace kiloservo::sim
