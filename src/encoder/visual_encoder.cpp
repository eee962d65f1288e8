// SPDX-License-Identifier: MIT
#include "kiloservo/encoder/visual_encoder.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "kiloservo/core/kth_smallest.hpp"
#include "kiloservo/core/robust_gate.hpp"
#include "kiloservo/io/config_schema.hpp"

namespace kiloservo::encoder {
namespace {

// The remainder of v modulo p, in [-p/2, p/2).
double remainder_of(double v, double p) noexcept { return v - std::floor(v / p + 0.5) * p; }

double median(std::span<double> values) noexcept { return kth_smallest(values, values.size() / 2); }

}  // namespace

const char* to_string(EncoderStatus status) noexcept {
  switch (status) {
    case EncoderStatus::ok:
      return "ok";
    case EncoderStatus::not_referenced:
      return "not_referenced";
    case EncoderStatus::too_few_features:
      return "too_few_features";
    case EncoderStatus::overspeed:
      return "overspeed";
    case EncoderStatus::prediction_uncertain:
      return "prediction_uncertain";
    case EncoderStatus::implausible_motion:
      return "implausible_motion";
    case EncoderStatus::lost:
      return "lost";
    case EncoderStatus::bad_time:
      return "bad_time";
  }
  return "unknown";
}

Error validate(const EncoderConfig& c) {
  Error errors;
  const auto check = [&errors](const char* name, double value, double lo, double hi,
                               const char* rule) {
    if (!(value >= lo && value <= hi)) {
      errors.add(std::string("encoder: ") + name + " = " + io::format_number(value) + ": " + rule);
    }
  };
  check("pitch_x_um", c.pitch_x_um, 1e-6, 1e9, "must be > 0");
  check("pitch_y_um", c.pitch_y_um, 1e-6, 1e9, "must be > 0");
  check("min_features", c.min_features, 1, 1 << 20, "must be in [1, 1048576]");
  check("max_features", c.max_features, std::max(c.min_features, 1), 1 << 20,
        "must be in [min_features, 1048576]");
  check("match_gate", c.match_gate, 0.01, 0.5, "must be in [0.01, 0.5]");
  check("max_motion_fraction", c.max_motion_fraction, 0.01, 0.5, "must be in [0.01, 0.5]");
  check("max_uncertainty_fraction", c.max_uncertainty_fraction, 0.01, 0.5,
        "must be in [0.01, 0.5]");
  check("max_acceleration_um_s2", c.max_acceleration_um_s2, 0, 1e12, "must be in [0, 1e12]");
  check("position_noise_um", c.position_noise_um, 0, 1e6, "must be in [0, 1e6]");
  check("model_error_um_s2", c.model_error_um_s2, 0, 1e12, "must be in [0, 1e12]");
  check("model_error_fraction", c.model_error_fraction, 0, 10, "must be in [0, 10]");
  check("reject_sigmas", c.reject_sigmas, 0, 100, "must be in [0, 100]");
  check("min_tolerance_px", c.min_tolerance_px, 0, 1e3, "must be in [0, 1000]");
  return errors;
}

Expected<VisualEncoder> VisualEncoder::create(const EncoderConfig& config,
                                              const calib::TelecentricCamera& camera) {
  if (Error e = validate(config); !e.empty()) return e;
  return VisualEncoder(config, camera);
}

VisualEncoder::VisualEncoder(const EncoderConfig& config, const calib::TelecentricCamera& camera)
    : config_(config),
      camera_(camera),
      pitch_um_{config.pitch_x_um, config.pitch_y_um},
      offset_um_(static_cast<std::size_t>(config.max_features)),
      error_um_(static_cast<std::size_t>(config.max_features)),
      sort_(static_cast<std::size_t>(config.max_features)) {
  // The floor in product µm: the tolerance along the image's axes through the camera.
  const calib::Mat2& m = camera.image_to_product();
  floor_um_ = config.min_tolerance_px * Vec2{std::hypot(m.a, m.b), std::hypot(m.c, m.d)};
}

void VisualEncoder::home(Vec2 position_um) noexcept {
  referenced_ = false;
  latched_ = false;
  velocity_known_ = false;
  home_um_ = position_um;
  home_velocity_um_s_ = {};
  home_velocity_known_ = false;
  model_ = false;
  n_segments_ = 0;
  a_known_max_before_ = {};
}

void VisualEncoder::home(Vec2 position_um, Vec2 velocity_um_s) noexcept {
  home(position_um);
  home_velocity_um_s_ = velocity_um_s;
  home_velocity_known_ = true;
}

void VisualEncoder::set_acceleration(Vec2 a, double from_t_s, Vec2 for_s) noexcept {
  if (!std::isfinite(a.x) || !std::isfinite(a.y) || !std::isfinite(from_t_s)) return;
  if (!(for_s.x >= 0.0) || !(for_s.y >= 0.0)) return;
  model_ = true;
  // A later command replaces what was commanded from its time on.
  while (n_segments_ > 0 && segments_[n_segments_ - 1].t_s >= from_t_s) --n_segments_;
  if (n_segments_ == kSegments) {
    // A gap this long (32 commands without a measurement, 32 ms at 1 kHz) is beyond the guard
    // anyway (prediction_uncertain): the oldest is dropped, and its motion with it. Nothing
    // steers by the prediction meanwhile (a hold's brake keeps its own model).
    for (std::size_t i = 1; i < n_segments_; ++i) segments_[i - 1] = segments_[i];
    --n_segments_;
  }
  segments_[n_segments_++] = {from_t_s, a, for_s};
}

void VisualEncoder::retime_acceleration(double from_t_s) noexcept {
  if (n_segments_ == 0 || !std::isfinite(from_t_s)) return;
  const Segment last = segments_[--n_segments_];
  set_acceleration(last.a_um_s2, from_t_s, last.for_s);
}

void VisualEncoder::known_motion(double t_s, Vec2& dx, Vec2& dv, bool magnitude) const noexcept {
  double dxa[2] = {0.0, 0.0}, dva[2] = {0.0, 0.0};
  for (int axis = 0; axis < 2; ++axis) {
    double& x = dxa[axis];
    double& v = dva[axis];
    for (std::size_t i = 0; i < n_segments_; ++i) {
      const Segment& seg = segments_[i];
      const double lo = std::max(seg.t_s, last_t_s_);
      const double hi = i + 1 < n_segments_ ? std::min(segments_[i + 1].t_s, t_s) : t_s;
      if (!(hi > lo)) continue;
      // The acceleration until its end, then the velocity reached.
      const double signed_a = axis == 0 ? seg.a_um_s2.x : seg.a_um_s2.y;
      const double a = magnitude ? std::abs(signed_a) : signed_a;
      const double end = seg.t_s + (axis == 0 ? seg.for_s.x : seg.for_s.y);
      const double dt = std::max(std::min(hi, end) - lo, 0.0);
      x += (hi - lo) * v + dt * (0.5 * dt + (hi - lo - dt)) * a;
      v += dt * a;
    }
  }
  dx = {dxa[0], dxa[1]};
  dv = {dva[0], dva[1]};
}

void VisualEncoder::restart_known_motion(double t_s) noexcept {
  // last_t_s_ is now t_s: what was commanded before it is history, but the one acting at t_s and
  // any later ones stay.
  Vec2 before;
  std::size_t first = 0;
  while (first + 1 < n_segments_ && segments_[first + 1].t_s <= t_s) ++first;
  for (std::size_t i = 0; i < n_segments_; ++i) {
    before = {std::max(before.x, std::abs(segments_[i].a_um_s2.x)),
              std::max(before.y, std::abs(segments_[i].a_um_s2.y))};
  }
  a_known_max_before_ = before;
  for (std::size_t i = first; i < n_segments_; ++i) segments_[i - first] = segments_[i];
  n_segments_ -= first;
}

Vec2 VisualEncoder::predict_um(double t_s) const noexcept {
  if (!referenced_) return home_um_;
  if (!velocity_known_) return last_um_;
  Vec2 dx, dv;
  known_motion(t_s, dx, dv);
  return last_um_ + (t_s - last_t_s_) * velocity_um_s_ + dx;
}

Vec2 VisualEncoder::predict_velocity_um_s(double t_s) const noexcept {
  if (!referenced_ || !velocity_known_) return velocity_um_s_;
  Vec2 dx, dv;
  known_motion(t_s, dx, dv);
  return velocity_um_s_ + dv;
}

Vec2 VisualEncoder::uncertainty_um(double t_s) const noexcept {
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  if (!referenced_ || !velocity_known_) return {kInfinity, kInfinity};
  const double tau = t_s - last_t_s_;
  const double growth = 0.5 * tau * (tau + last_dt_s_);
  const double noise = config_.position_noise_um;
  if (!model_) {
    const double a = config_.max_acceleration_um_s2;
    return {a * growth + noise, a * growth + noise};
  }
  // The commanded accelerations before the last measurement (through the velocity estimate,
  // τ·dt/2) and the commanded motion since, |a| integrated exactly: a brake that has ended adds
  // the motion it commanded, not its acceleration over the whole gap.
  Vec2 before = a_known_max_before_;
  for (std::size_t i = 0; i < n_segments_ && segments_[i].t_s < last_t_s_; ++i) {
    before = {std::max(before.x, std::abs(segments_[i].a_um_s2.x)),
              std::max(before.y, std::abs(segments_[i].a_um_s2.y))};
  }
  Vec2 commanded_um, commanded_v;
  known_motion(t_s, commanded_um, commanded_v, /*magnitude=*/true);
  const auto axis = [&](double a_before, double motion_um) {
    return config_.model_error_um_s2 * growth +
           config_.model_error_fraction * (a_before * 0.5 * tau * last_dt_s_ + motion_um) + noise;
  };
  return {axis(before.x, commanded_um.x), axis(before.y, commanded_um.y)};
}

Vec2 VisualEncoder::predicted_image_shift_px(double t_s) const noexcept {
  if (!referenced_) return {};
  // The camera moving +d over the product moves the features by −A·d in the image.
  return camera_.product_to_image() * (previous_um_ - predict_um(t_s));
}

EncoderStatus VisualEncoder::finish(EncoderStatus status) noexcept {
  out_.status = status;
  ++counts_[static_cast<std::size_t>(status)];
  return status;
}

EncoderStatus VisualEncoder::step(std::span<const detect::Feature> features, double t_s) noexcept {
  const std::size_t n = std::min(features.size(), offset_um_.size());
  for (std::size_t k = 0; k < n; ++k) offset_um_[k] = camera_.to_product(features[k].centre_px);
  out_.t_s = t_s;
  out_.matched = 0;
  out_.outliers = 0;
  return referenced_ ? measure_prepared(n, t_s) : reference(n);
}

EncoderStatus VisualEncoder::step(std::span<const Vec2> centres_px, double t_s) noexcept {
  const std::size_t n = std::min(centres_px.size(), offset_um_.size());
  for (std::size_t k = 0; k < n; ++k) offset_um_[k] = camera_.to_product(centres_px[k]);
  out_.t_s = t_s;
  out_.matched = 0;
  out_.outliers = 0;
  return referenced_ ? measure_prepared(n, t_s) : reference(n);
}

// Robust lattice fit of offset_um_[0, n) around `predicted`: e (median remainder), the lattice
// gate, then the consistency gate about e, and the inliers' mean remainder; returns the inlier
// count.
int VisualEncoder::match(std::size_t n, Vec2 predicted, Vec2& mean_error, double& rms) noexcept {
  for (std::size_t k = 0; k < n; ++k) {
    const Vec2 l = predicted + offset_um_[k] - lattice_offset_um_;
    error_um_[k] = {remainder_of(l.x, pitch_um_.x), remainder_of(l.y, pitch_um_.y)};
  }
  Vec2 e;
  for (int axis = 0; axis < 2; ++axis) {
    for (std::size_t k = 0; k < n; ++k) sort_[k] = axis == 0 ? error_um_[k].x : error_um_[k].y;
    const double m = median({sort_.data(), n});
    const double p = axis == 0 ? pitch_um_.x : pitch_um_.y;
    // Remainders that wrapped around ±p/2 rejoin the median's side.
    for (std::size_t k = 0; k < n; ++k) {
      double& r = axis == 0 ? error_um_[k].x : error_um_[k].y;
      r = m + remainder_of(r - m, p);
    }
    (axis == 0 ? e.x : e.y) = m;
  }
  const auto within = [&](std::size_t k, Vec2 gate) {
    const Vec2 d = error_um_[k] - e;
    return std::abs(d.x) <= gate.x && std::abs(d.y) <= gate.y;
  };
  const auto count_within = [&](Vec2 gate) {
    std::size_t count = 0;
    for (std::size_t k = 0; k < n; ++k) count += within(k, gate) ? 1u : 0u;
    return count;
  };
  // The lattice gate, then the consistency gate: per axis robust_gate() of the lattice's inliers'
  // distances from e, no wider than the lattice gate, where it leaves min_features.
  Vec2 gate = config_.match_gate * pitch_um_;
  if (config_.reject_sigmas > 0.0 && count_within(gate) > 0) {
    Vec2 consistent = gate;
    for (int axis = 0; axis < 2; ++axis) {
      std::size_t m = 0;
      for (std::size_t k = 0; k < n; ++k) {
        if (!within(k, gate)) continue;
        sort_[m++] = std::abs(axis == 0 ? error_um_[k].x - e.x : error_um_[k].y - e.y);
      }
      double& g = axis == 0 ? consistent.x : consistent.y;
      g = std::min(g, robust_gate(median({sort_.data(), m}), config_.reject_sigmas,
                                  axis == 0 ? floor_um_.x : floor_um_.y));
    }
    if (count_within(consistent) >= static_cast<std::size_t>(config_.min_features)) {
      gate = consistent;
    }
  }
  Vec2 sum;
  int count = 0;
  for (std::size_t k = 0; k < n; ++k) {
    if (!within(k, gate)) continue;
    sum += error_um_[k];
    ++count;
  }
  out_.outliers = static_cast<int>(n) - count;
  if (count == 0) return 0;
  mean_error = (1.0 / count) * sum;
  double ss = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    if (!within(k, gate)) continue;
    const Vec2 f = error_um_[k] - mean_error;
    ss += dot(f, f);
  }
  rms = std::sqrt(ss / count);
  return count;
}

EncoderStatus VisualEncoder::reference(std::size_t n) noexcept {
  out_.position_um = home_um_;
  out_.velocity_um_s = home_velocity_um_s_;
  if (n < static_cast<std::size_t>(config_.min_features))
    return finish(EncoderStatus::not_referenced);
  // The lattice anchored at the centre nearest the principal point.
  std::size_t anchor = 0;
  for (std::size_t k = 1; k < n; ++k) {
    if (dot(offset_um_[k], offset_um_[k]) < dot(offset_um_[anchor], offset_um_[anchor])) anchor = k;
  }
  lattice_offset_um_ = home_um_ + offset_um_[anchor];
  Vec2 mean_error;
  double rms = 0.0;
  const int matched = match(n, home_um_, mean_error, rms);
  if (matched < config_.min_features) return finish(EncoderStatus::not_referenced);
  lattice_offset_um_ += mean_error;  // the reference frame has zero mean remainder
  referenced_ = true;
  latched_ = false;
  velocity_known_ = home_velocity_known_;
  velocity_um_s_ = home_velocity_um_s_;
  last_um_ = previous_um_ = home_um_;
  last_t_s_ = previous_t_s_ = out_.t_s;
  last_dt_s_ = 0.0;
  n_recent_dt_ = next_recent_dt_ = 0;
  restart_known_motion(out_.t_s);
  out_.matched = matched;
  out_.prediction_error_um = {};
  out_.residual_rms_um = rms;
  return finish(EncoderStatus::ok);
}

EncoderStatus VisualEncoder::measure_prepared(std::size_t n, double t_s) noexcept {
  if (!(t_s > previous_t_s_) || !std::isfinite(t_s)) {
    out_.t_s = previous_t_s_;
    return finish(EncoderStatus::bad_time);
  }
  const Vec2 predicted = predict_um(t_s);
  const double frame_dt = t_s - previous_t_s_;
  previous_t_s_ = t_s;
  previous_um_ = predicted;
  out_.position_um = predicted;
  out_.velocity_um_s = velocity_um_s_;
  out_.prediction_error_um = {};
  if (latched_) return finish(EncoderStatus::lost);
  const auto latch = [this](EncoderStatus s) {
    latched_ = true;
    return finish(s);
  };
  // The plausible prediction error per axis.
  Vec2 plausible = config_.max_motion_fraction * pitch_um_;
  if (velocity_known_) {
    // The predicted motion per frame: the velocity over one frame interval (the shortest of this
    // one and the last 16 measured ones: after frames that did not arrive, or frames a stalled
    // camera spread out, the gap is not a frame; what the gap risks, the uncertainty check below
    // bounds).
    double dt = frame_dt;
    for (std::size_t i = 0; i < n_recent_dt_; ++i) dt = std::min(dt, recent_dt_s_[i]);
    const Vec2 motion = dt * predict_velocity_um_s(t_s);
    if (std::abs(motion.x) > config_.max_motion_fraction * pitch_um_.x ||
        std::abs(motion.y) > config_.max_motion_fraction * pitch_um_.y) {
      return latch(EncoderStatus::overspeed);
    }
    // Per axis: the lattice is ambiguous along an axis once the error there nears half its pitch.
    const Vec2 u = uncertainty_um(t_s);
    if (u.x > config_.max_uncertainty_fraction * pitch_um_.x ||
        u.y > config_.max_uncertainty_fraction * pitch_um_.y) {
      return latch(EncoderStatus::prediction_uncertain);
    }
    plausible = u;
  }
  Vec2 mean_error;
  double rms = 0.0;
  const int matched = match(n, predicted, mean_error, rms);
  if (matched < config_.min_features) return finish(EncoderStatus::too_few_features);
  out_.prediction_error_um = -1.0 * mean_error;
  if (std::abs(mean_error.x) > plausible.x || std::abs(mean_error.y) > plausible.y) {
    return latch(EncoderStatus::implausible_motion);
  }
  const Vec2 measured = predicted - mean_error;
  const double tau = t_s - last_t_s_;
  // The mean velocity over the interval; with a commanded motion, its end velocity (the known
  // acceleration's lag removed: v_end = mean − dx/τ + dv).
  Vec2 dx, dv;
  known_motion(t_s, dx, dv);
  velocity_um_s_ = (1.0 / tau) * (measured - last_um_ - dx) + dv;
  velocity_known_ = true;
  last_dt_s_ = tau;
  recent_dt_s_[next_recent_dt_] = tau;
  next_recent_dt_ = (next_recent_dt_ + 1) % recent_dt_s_.size();
  n_recent_dt_ = std::min(n_recent_dt_ + 1, recent_dt_s_.size());
  last_um_ = previous_um_ = measured;
  last_t_s_ = t_s;
  restart_known_motion(t_s);
  out_.position_um = measured;
  out_.velocity_um_s = velocity_um_s_;
  out_.matched = matched;
  out_.residual_rms_um = rms;
  return finish(EncoderStatus::ok);
}

}  // namespace kiloservo::encoder
