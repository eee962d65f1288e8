// SPDX-License-Identifier: MIT
#include "kiloservo/sim/live_stage.hpp"

#include <algorithm>

namespace kiloservo::sim {

LiveStage::LiveStage(const StageConfig& config) {
  auto s = XyStage::create(config);
  if (s) stage_.emplace(std::move(*s));
}

void LiveStage::reset(double t_s) noexcept {
  std::lock_guard lock(mutex_);
  Command dropped;
  while (inbox_.pop(dropped)) {
  }
  have_next_ = false;
  last_command_s_ = -std::numeric_limits<double>::infinity();
  if (stage_) stage_->reset();
  force_n_ = {};
  until_s_ = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
  t_s_ = t_s;
}

bool LiveStage::command(Vec2 force_n, double t_s, Vec2 for_s) noexcept {
  last_command_s_ = std::max(t_s, last_command_s_);  // never before the one given before it
  if (inbox_.push({force_n, last_command_s_, for_s})) return true;
  dropped_.fetch_add(1, std::memory_order_relaxed);
  return false;
}

void LiveStage::take(const Command& command) noexcept {
  force_n_ = command.force_n;
  const double from = std::max(command.t_s, t_s_);
  until_s_ = {from + command.for_s.x, from + command.for_s.y};
}

void LiveStage::integrate_to(double t_s) noexcept {
  if (!stage_) return;
  // In pieces at the ends of the axes' forces.
  while (t_s > t_s_) {
    double to = t_s;
    if (until_s_.x > t_s_) to = std::min(to, until_s_.x);
    if (until_s_.y > t_s_) to = std::min(to, until_s_.y);
    const Vec2 f{t_s_ < until_s_.x ? force_n_.x : 0.0, t_s_ < until_s_.y ? force_n_.y : 0.0};
    stage_->step(f, to - t_s_);
    t_s_ = to;
  }
}

void LiveStage::advance(double t_s) noexcept {
  // The commands in the order sent, each from its time (or from t_s_, if that has passed).
  for (;;) {
    if (!have_next_ && !inbox_.pop(next_)) break;
    have_next_ = true;
    if (next_.t_s > t_s) break;  // and so are the ones after it
    integrate_to(next_.t_s);
    take(next_);
    have_next_ = false;
  }
  integrate_to(t_s);
}

void LiveStage::state(double t_s, Vec2& position_um, Vec2& velocity_um_s,
                      Vec2& acceleration_um_s2) noexcept {
  std::lock_guard lock(mutex_);
  advance(t_s);
  if (!stage_) return;
  position_um = stage_->position_um();
  velocity_um_s = stage_->velocity_um_s();
  acceleration_um_s2 = stage_->acceleration_um_s2();
}

}  // namespace kiloservo::sim
