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
  if (stage_) stage_->reset();
  force_n_ = {};
  until_s_ = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
  t_s_ = t_s;
  n_pending_ = 0;
}

void LiveStage::take(const Pending& command) noexcept {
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
  std::size_t k = 0;
  for (; k < n_pending_ && pending_[k].t_s <= t_s; ++k) {
    integrate_to(pending_[k].t_s);
    take(pending_[k]);
  }
  for (std::size_t i = k; i < n_pending_; ++i) pending_[i - k] = pending_[i];
  n_pending_ -= k;
  integrate_to(t_s);
}

void LiveStage::command(Vec2 force_n, double t_s, Vec2 for_s) noexcept {
  std::lock_guard lock(mutex_);
  const double t = std::max({t_s, t_s_, n_pending_ > 0 ? pending_[n_pending_ - 1].t_s : t_s});
  if (n_pending_ == kPending) {  // eight commands ahead of the plant: the oldest acts now
    take(pending_[0]);
    for (std::size_t i = 1; i < n_pending_; ++i) pending_[i - 1] = pending_[i];
    --n_pending_;
  }
  const Pending c{force_n, t, for_s};
  if (t <= t_s_) {
    take(c);
    return;
  }
  pending_[n_pending_++] = c;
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
