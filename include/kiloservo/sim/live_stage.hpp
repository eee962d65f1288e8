// SPDX-License-Identifier: MIT
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <mutex>
#include <optional>

#include "kiloservo/core/spsc_ring.hpp"
#include "kiloservo/core/vec2.hpp"
#include "kiloservo/sim/stage_config.hpp"
#include "kiloservo/sim/xy_stage.hpp"

namespace kiloservo::sim {

// The simulated stage on a clock of the caller's (the host's steady clock in the virtual camera),
// driven by the loop and read by the renderer. Its drive applies each force command from the time
// the command names: now, or later, as a drive that latches its commands at a fixed delay after
// the exposure (the loop's design delay) does. The stage is integrated lazily, by whoever reads
// its state, up to the time they read it.
//
// Threads. command() is for one thread, the drive's caller (the loop): it puts the command in a
// lock-free ring and returns, wait-free and without a lock, so that the loop never waits for a
// renderer that is integrating. state() may be called from any thread: the readers take a mutex
// among themselves, take the commands from the ring and integrate. A command thus acts at its
// own time however late the next reader comes (a renderer that stalled while the loop braked:
// the brake acts from when it was sent, not from the stall's start). Allocation-free after
// construction.
class LiveStage {
 public:
  // Commands not yet read that the ring holds: 4 s of a 1 kHz loop.
  static constexpr std::size_t kCommands = 4096;
  explicit LiveStage(const StageConfig& config);
  // At rest at the origin, its clock starting at `t_s` (host steady clock); commands not yet
  // acting are dropped. Set-up: not while command() runs.
  void reset(double t_s) noexcept;
  // `force_n` from `t_s` on (host steady clock; a time the stage was already read at: from then),
  // each axis's for `for_s` at most (then none: a brake that ends where it stops the stage,
  // whenever the next command comes). Commands take effect in the order given; a later one never
  // acts before an earlier one. One thread only; false when the ring is full (no reader for
  // kCommands commands): the command is dropped and counted.
  bool command(Vec2 force_n, double t_s,
               Vec2 for_s = {std::numeric_limits<double>::infinity(),
                             std::numeric_limits<double>::infinity()}) noexcept;
  // Integrates up to `t_s`; the state then.
  void state(double t_s, Vec2& position_um, Vec2& velocity_um_s, Vec2& acceleration_um_s2) noexcept;
  [[nodiscard]] std::uint64_t dropped_commands() const noexcept {
    return dropped_.load(std::memory_order_relaxed);
  }

 private:
  struct Command {
    Vec2 force_n;
    double t_s = 0.0;
    Vec2 for_s;
  };
  void advance(double t_s) noexcept;
  void integrate_to(double t_s) noexcept;
  void take(const Command& command) noexcept;
  std::optional<XyStage> stage_;
  // The loop's side.
  SpscRing<Command> inbox_{kCommands};
  double last_command_s_ = -std::numeric_limits<double>::infinity();
  std::atomic<std::uint64_t> dropped_{0};
  // The readers' side, under mutex_.
  std::mutex mutex_;
  Vec2 force_n_;
  Vec2 until_s_;  // per axis, when the force in effect ends
  double t_s_ = 0.0;
  Command next_;  // taken from the ring, not yet acting (its time is later than t_s_)
  bool have_next_ = false;
};

}  // namespace kiloservo::sim
