// SPDX-License-Identifier: MIT
#include "kiloservo/control/closed_loop.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "kiloservo/core/image.hpp"
#include "kiloservo/sim/camera_simulator.hpp"
#include "kiloservo/sim/xy_stage.hpp"

namespace kiloservo::control {
namespace {

using Clock = std::chrono::steady_clock;

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(std::ceil(p * static_cast<double>(v.size()))) - 1;
  return v[std::min(i, v.size() - 1)];
}

bool finite(Vec2 v) { return std::isfinite(v.x) && std::isfinite(v.y); }

// The brake's open-loop model (the controlled stop, the hold): the velocity when its last
// command began to act goes on under that command's deceleration for as long as the command acted
// (`elapsed`, and no longer than its for_s: it ends at rest); the next force is sized to stop
// within a period at most stop_decel, and ends where it stops the stage (for_s), so that a next
// command that comes late, or not at all, does not drive the stage back. (Stepping the model a
// period a command instead, a tick that came late found the stage stopped where the model had it
// moving, and braked it backwards.)
Vec2 stop_force(ServoLoop::Brake& brake, const FeedForwardModel& mx, const FeedForwardModel& my,
                double decel_m_s2, double elapsed_s, double period_s, Vec2& for_s) noexcept {
  constexpr double kForever = std::numeric_limits<double>::infinity();
  Vec2 f;
  for_s = {kForever, kForever};
  double* v[2] = {&brake.velocity_um_s.x, &brake.velocity_um_s.y};
  double* acc[2] = {&brake.acceleration_um_s2.x, &brake.acceleration_um_s2.y};
  double* lasts[2] = {&brake.for_s.x, &brake.for_s.y};
  double* out[2] = {&f.x, &f.y};
  double* out_for[2] = {&for_s.x, &for_s.y};
  const FeedForwardModel* m[2] = {&mx, &my};
  for (int i = 0; i < 2; ++i) {
    const double before = *v[i];
    *v[i] = before + *acc[i] * std::min(std::max(elapsed_s, 0.0), *lasts[i]);
    if (*v[i] * before < 0.0) *v[i] = 0.0;
    *acc[i] = 0.0;
    *lasts[i] = kForever;
    const double vel = *v[i] * 1e-6;
    if (std::abs(vel) < 1e-6) {
      *v[i] = 0.0;
      continue;
    }
    const double a = -std::copysign(std::min(decel_m_s2, std::abs(vel) / period_s), vel);
    // Friction already brakes: the motor adds only what the deceleration needs beyond it.
    const double friction = m[i]->viscous_n_s_per_m * vel + m[i]->coulomb_n * std::tanh(vel / 5e-5);
    double force = m[i]->mass_kg * a + friction;
    if (force * vel > 0.0) force = 0.0;                         // never push along the motion
    const double a_model = (force - friction) / m[i]->mass_kg;  // m/s², against the motion
    *out[i] = force;
    if (a_model * vel < 0.0) {
      *acc[i] = a_model * 1e6;
      *lasts[i] = std::abs(vel / a_model);
      if (force != 0.0) *out_for[i] = *lasts[i];
    }
  }
  return f;
}

// The acceleration a force gives the stage through the plant model (µm/s²). Near rest (within
// five stick velocities, where the measured velocity's noise would swing the smoothed Coulomb
// term) a force below the Coulomb friction moves nothing, and above it only the excess does.
double model_acceleration(double force_n, double v_um_s, const FeedForwardModel& m) noexcept {
  const double v = v_um_s * 1e-6;
  if (std::abs(v_um_s) < 5.0 * m.stick_velocity_um_s) {
    const double excess = std::abs(force_n) - m.coulomb_n;
    if (excess <= 0.0) return 0.0;
    return (std::copysign(excess, force_n) - m.viscous_n_s_per_m * v) / m.mass_kg * 1e6;
  }
  const double friction =
      m.viscous_n_s_per_m * v + m.coulomb_n * std::tanh(v_um_s / m.stick_velocity_um_s);
  return (force_n - friction) / m.mass_kg * 1e6;
}

}  // namespace

Expected<ServoLoop> ServoLoop::create(const ClosedLoopConfig& cfg) {
  Error errors;
  const double T = 1.0 / cfg.scene.camera.fps;
  const double exposure = cfg.scene.camera.exposure_s;
  errors.merge(sim::validate(cfg.scene));
  errors.merge(sim::validate(cfg.stage));
  errors.merge(validate(cfg.control, T, exposure));
  if (cfg.max_skipped_frames < 0 || cfg.max_skipped_frames > 1000) {
    errors.add("loop: max_skipped_frames = " + std::to_string(cfg.max_skipped_frames) +
               ": must be in [0, 1000]");
  }
  if (!errors.empty()) return errors;
  ServoLoop s;
  s.config_ = cfg;
  s.period_s_ = T;
  const calib::CameraParams params = sim::camera_params(cfg.scene.camera);
  auto camera = calib::TelecentricCamera::create(params);
  if (!camera) return camera.error();
  s.camera_.emplace(std::move(*camera));
  encoder::FrameEncoderConfig fec;
  fec.tracking.detector = cfg.detector;
  fec.encoder.pitch_x_um = cfg.scene.pattern.pitch_x_um;
  fec.encoder.pitch_y_um = cfg.scene.pattern.pitch_y_um;
  // The guard's unexplained acceleration: the model's force uncertainty on the lighter axis.
  fec.encoder.model_error_um_s2 =
      cfg.control.model_error_n / std::min(cfg.stage.x.mass_kg, cfg.stage.y.mass_kg) * 1e6;
  auto frame_encoder = encoder::FrameEncoder::create(fec, *s.camera_, cfg.scene.camera.width_px,
                                                     cfg.scene.camera.height_px);
  if (!frame_encoder) return frame_encoder.error();
  s.encoder_.emplace(std::move(*frame_encoder));
  auto sg = StopAndGo::create(stop_and_go_config(cfg.control, params, T, exposure));
  if (!sg) return sg.error();
  s.sg_.emplace(std::move(*sg));
  ConstantVelocityConfig cvc;
  cvc.v_desired_um_s = cfg.velocity_um_s;
  cvc.horizon = cfg.control.horizon;
  cvc.run_up_s = cfg.control.run_up_s;
  s.delay_s_ = control::sample_to_force_delay_s(cfg.control, exposure);
  cvc.feedforward_lead_s = s.delay_s_ + 0.5 * T;
  auto cv = ConstantVelocity::create(cvc);
  if (!cv) return cv.error();
  s.cv_.emplace(std::move(*cv));
  s.mx_ = feedforward_model(cfg.stage.x);
  s.my_ = feedforward_model(cfg.stage.y);
  s.ax_ = AxisController(tune(cfg.control, cfg.stage.x), s.mx_, T, cfg.control.feedforward);
  s.ay_ = AxisController(tune(cfg.control, cfg.stage.y), s.my_, T, cfg.control.feedforward);
  s.row_.reserve(64);
  s.reset();
  return s;
}

void ServoLoop::reset() noexcept {
  // A stage the loop drives starts at rest; one it only watches may already move.
  if (config_.forces_act) {
    encoder_->home({0.0, 0.0}, {0.0, 0.0});
  } else {
    encoder_->home({0.0, 0.0});
  }
  sg_->reset();
  ax_.reset();
  ay_.reset();
  row_.clear();
  out_ = ServoOutput{};
  row_y_um_ = std::numeric_limits<double>::quiet_NaN();
  leading_x_um_ = -std::numeric_limits<double>::infinity();
  last_t_s_ = 0.0;
  last_meas_um_ = {};
  last_velocity_um_s_ = {};
  coast_frames_ = 0;
  skipped_in_row_ = 0;
  started_ = false;
  stop_active_ = false;
  holding_ = false;
  stop_brake_ = hold_brake_ = {};
  command_from_s_ = -std::numeric_limits<double>::infinity();
  command_t_s_ = -std::numeric_limits<double>::infinity();
  brake_t_s_ = std::numeric_limits<double>::quiet_NaN();
  holds_ = resumed_ = 0;
  faults_ = 0;
  steps_seen_ = 0;
  first_fault_ = nullptr;
  first_fault_t_s_ = 0.0;
}

void ServoLoop::servo(Vec2 meas, double t, bool measured, const char*& fault) noexcept {
  const bool cv_mode = config_.mode == LoopMode::kConstantVelocity;
  const Vec2 pitch{config_.scene.pattern.pitch_x_um, config_.scene.pattern.pitch_y_um};
  const double v_des = config_.velocity_um_s;
  out_.servoed = true;
  if (cv_mode) {
    bool entered = false;
    if (measured) {
      const auto features = encoder_->tracking().features();
      // The row's features in stage coordinates: where the stage puts the camera centre on them.
      row_.clear();
      if (std::isnan(row_y_um_)) {
        double best = 1e300;
        for (const auto& f : features) {
          const Vec2 d = camera_->to_product(f.centre_px);
          if (std::abs(d.y) < best) {
            best = std::abs(d.y);
            row_y_um_ = meas.y + d.y;
          }
        }
      }
      double lead = -std::numeric_limits<double>::infinity();
      for (const auto& f : features) {
        const Vec2 d = camera_->to_product(f.centre_px);
        const Vec2 s = meas + d;
        if (std::abs(s.y - row_y_um_) > 0.5 * pitch.y) continue;
        row_.push_back({s.x, s.y});
        lead = std::max(lead, s.x * (v_des > 0 ? 1.0 : -1.0));
      }
      // Beyond the view: the lattice (the calibration's pitch) from the farthest one seen.
      if (!row_.empty()) {
        const RowFeature far = *std::max_element(row_.begin(), row_.end(), [&](auto a, auto b) {
          return a.x_um * v_des < b.x_um * v_des;
        });
        const double step = std::copysign(pitch.x, v_des);
        const auto horizon = static_cast<std::size_t>(config_.control.horizon);
        for (std::size_t i = 1; i <= horizon; ++i) {
          row_.push_back({far.x_um + static_cast<double>(i) * step, far.y_um});
        }
      }
      entered = lead > leading_x_um_ + 0.5 * pitch.x;
      if (entered) leading_x_um_ = lead;
    }
    // A skipped frame keeps the last row: its features do not move in stage coordinates.
    if (!started_) {
      // From where the stage will be when the first force acts (after a hold, the last brake
      // still moves it until then; a frame handled late acts later).
      const Vec2 from = encoder_->encoder().predict_um(acts_s_);
      cv_->start(acts_s_, finite(from) ? from : meas, row_);
      started_ = true;
    }
    const auto s = cv_->step(t, row_, entered);
    if (row_.empty() && !cv_->running_up()) fault = "row-lost";
    if (s == ConstantVelocityStatus::kBeyondPlan || s == ConstantVelocityStatus::kNonFinite) {
      fault = to_string(s);
    }
    const auto& rx = cv_->reference_x();
    const auto& ry = cv_->reference_y();
    const auto& fx = cv_->feedforward_x();
    const auto& fy = cv_->feedforward_y();
    out_.reference_um = {rx.q, ry.q};
    ax_.step(rx.q - meas.x, fx.v, fx.a);
    ay_.step(ry.q - meas.y, fy.v, fy.a);
  } else if (measured) {
    const auto s = sg_->step(t, encoder_->tracking().features(), meas);
    if (is_fault(s)) fault = to_string(s);
    out_.reference_um = meas + sg_->error_um();
    ax_.step(sg_->error_um().x, sg_->v_ref_um_s().x, sg_->a_ref_um_s2().x);
    ay_.step(sg_->error_um().y, sg_->v_ref_um_s().y, sg_->a_ref_um_s2().y);
    if (fault == nullptr && sg_->steps() != steps_seen_) {
      steps_seen_ = sg_->steps();
      out_.new_step = true;
    }
  } else if (sg_->predict(t, meas) == StopAndGoStatus::kMoving) {
    // A frame without a measurement during a move: the move goes on, on the target where the
    // predicted position puts it (holding the force would hold the move's acceleration).
    out_.reference_um = meas + sg_->error_um();
    ax_.step(sg_->error_um().x, sg_->v_ref_um_s().x, sg_->a_ref_um_s2().x);
    ay_.step(sg_->error_um().y, sg_->v_ref_um_s().y, sg_->a_ref_um_s2().y);
  } else {
    // Settling or between steps: the dwell needs measurements; the last force is held.
    out_.reference_um = meas + sg_->error_um();
    return;
  }
  out_.force_n = {ax_.force_n(), ay_.force_n()};
  out_.force_for_s = {std::numeric_limits<double>::infinity(),
                      std::numeric_limits<double>::infinity()};
  if (!finite(out_.force_n)) fault = "non-finite";
}

void ServoLoop::finish(const char* fault, double t, double acts_s) noexcept {
  if (fault != nullptr && !stop_active_) {
    stop_active_ = true;
    // Braking already (a hold): the brake goes on from where it is, not from the old velocity.
    if (holding_) {
      stop_brake_ = hold_brake_;
    } else {
      // From the velocity the stage has when the brake acts: the encoder's prediction, its last
      // measurement and the forces commanded since. (From the last measurement itself, a fault
      // after four periods skipped mid-move braked for the velocity before them, and 30 ms on
      // the stage still moved at 11 mm/s; an overspeed after a host stall, under a force at its
      // limit, for the velocity before that force: the stage coasted on at 130 mm/s.)
      brake_t_s_ = std::numeric_limits<double>::quiet_NaN();
      const Vec2 v = encoder_->encoder().predict_velocity_um_s(acts_s);
      stop_brake_ = {finite(v)                     ? v
                     : finite(last_velocity_um_s_) ? last_velocity_um_s_
                                                   : Vec2{},
                     {},
                     {}};
    }
    holding_ = false;
    ++faults_;
    if (first_fault_ == nullptr) {
      first_fault_ = fault;
      first_fault_t_s_ = t;
    }
  }
  if (stop_active_) {
    out_.force_n = stop_force(stop_brake_, mx_, my_, config_.control.stop_decel_m_s2,
                              brake_elapsed(acts_s), period_s_, out_.force_for_s);
    out_.status = fault != nullptr ? fault : "stopped";
  }
  last_t_s_ = t;
  // The motion this force commands from when it acts on: the encoder's prediction includes it.
  // Never before the previous command, and just after it rather than in its place (a frame
  // handled late, after a stall's brake commands, is commanded now, not at its own time: the
  // previous command acted until then; replacing it from its own start, the prediction lost that
  // brake's motion, 8 µm over 4 ms, and the next frame's was implausible).
  const Vec2 v = encoder_->encoder().predict_velocity_um_s(t);
  if (config_.forces_act && finite(v) && finite(out_.force_n)) {
    command_from_s_ = std::max(
        std::nextafter(command_from_s_, std::numeric_limits<double>::infinity()), t + delay_s_);
    command_t_s_ = t;
    encoder_->set_acceleration({model_acceleration(out_.force_n.x, v.x, mx_),
                                model_acceleration(out_.force_n.y, v.y, my_)},
                               command_from_s_, out_.force_for_s);
  }
}

void ServoLoop::applied(double t_s) noexcept {
  if (!std::isfinite(t_s) || command_t_s_ != last_t_s_) return;
  command_from_s_ = t_s;
  encoder_->retime_acceleration(t_s);
}

// The time the brake's last command acted before the one acting from `acts_s` (frames handled in
// a burst after a stall are not periods of braking; one handled late, with an earlier time, none).
double ServoLoop::brake_elapsed(double acts_s) noexcept {
  double elapsed = 0.0;
  if (std::isfinite(brake_t_s_)) elapsed = std::max(acts_s - brake_t_s_, 0.0);
  brake_t_s_ = std::isfinite(brake_t_s_) ? std::max(brake_t_s_, acts_s) : acts_s;
  return elapsed;
}

void ServoLoop::resume() noexcept {
  holding_ = false;
  ++resumed_;
  ax_.reset();
  ay_.reset();
  started_ = false;  // constant velocity: a new run-up from here
  leading_x_um_ = -std::numeric_limits<double>::infinity();
  coast_frames_ = 0;
  skipped_in_row_ = 0;
}

ServoStatus ServoLoop::hold(double t) noexcept {
  out_.detect_us = 0.0;
  out_.new_step = false;
  out_.servoed = false;
  out_.position_ok = false;
  if (stop_active_) {
    finish(nullptr, t, t);
    return ServoStatus::kStopping;
  }
  if (!holding_) {
    // From the encoder's prediction at the silence's start, then the brake's own model: the
    // prediction without measurements is only as good as its model of the commands.
    holding_ = true;
    brake_t_s_ = std::numeric_limits<double>::quiet_NaN();
    ++holds_;
    const Vec2 v = encoder_->encoder().predict_velocity_um_s(t);
    hold_brake_ = {finite(v) ? v : Vec2{}, {}, {}};
  }
  const Vec2 predicted = encoder_->encoder().predict_um(t);
  out_.measured_um = out_.reference_um = predicted;
  const char* fault = finite(predicted) ? nullptr : "non-finite";
  if (fault == nullptr) {
    out_.force_n = stop_force(hold_brake_, mx_, my_, config_.control.stop_decel_m_s2,
                              brake_elapsed(t), period_s_, out_.force_for_s);
    out_.status = "hold";
  }
  finish(fault, t, t);
  return stop_active_ ? ServoStatus::kStopping : ServoStatus::kServoing;
}

ServoStatus ServoLoop::step(ConstGrayView image, double t, double acts_s) noexcept {
  acts_s_ = std::max(t + delay_s_, std::isfinite(acts_s) ? acts_s : t + delay_s_);
  const auto c0 = Clock::now();
  const auto enc_status = encoder_->step(image, t);
  const auto c1 = Clock::now();
  const auto& eo = encoder_->encoder().output();
  out_.measured_um = eo.position_um;
  out_.reference_um = eo.position_um;
  out_.detect_us = std::chrono::duration<double, std::micro>(c1 - c0).count();
  out_.status = "ok";
  out_.new_step = false;
  out_.servoed = false;
  out_.position_ok = enc_status == encoder::EncoderStatus::ok;
  skipped_in_row_ = 0;
  const char* fault = encoder_fault(enc_status);
  last_meas_um_ = eo.position_um;
  last_velocity_um_s_ = eo.velocity_um_s;
  if (holding_ && !stop_active_ && fault == nullptr) {
    // Frames are back and the position re-acquired: brake on to rest from the velocity each
    // frame measures (open loop only across frames without a measurement: the brake's model
    // alone overshoots rest when its commands go out late), then servo from there. The velocity
    // is the one the stage will have when this force acts, the sample-to-force delay on (the
    // previous brake acts until then), and rest is a measured rest: within the stick velocity,
    // where friction holds the stage. (Sized from the measurement itself and ending on the
    // model's word, the brake overshot rest by a delay's braking, or by a period's when a
    // command went out late, and the run-up began from a stage moving at ~1.5 mm/s.) A frame
    // handled late acts later: the hold's brake commands until then are in the prediction (sized
    // at the frame's own time, a brake for a stage the hold had already stopped drove it back).
    if (enc_status == encoder::EncoderStatus::ok && finite(eo.velocity_um_s)) {
      if (const Vec2 v = encoder_->encoder().predict_velocity_um_s(acts_s_); finite(v)) {
        hold_brake_ = {v, {}, {}};  // measured: the model starts again from here
        brake_t_s_ = std::numeric_limits<double>::quiet_NaN();
        const auto rest = [](double& vel, double band) {
          if (std::abs(vel) < band) vel = 0.0;
        };
        rest(hold_brake_.velocity_um_s.x, mx_.stick_velocity_um_s);
        rest(hold_brake_.velocity_um_s.y, my_.stick_velocity_um_s);
      }
    }
    const Vec2 v = hold_brake_.velocity_um_s;
    if (v.x != 0.0 || v.y != 0.0) {
      out_.force_n = stop_force(hold_brake_, mx_, my_, config_.control.stop_decel_m_s2,
                                brake_elapsed(acts_s_), period_s_, out_.force_for_s);
      out_.status = "hold";
      finish(nullptr, t, acts_s_);
      return ServoStatus::kServoing;
    }
    resume();
  }
  if (!stop_active_ && fault == nullptr) servo(eo.position_um, t, true, fault);
  finish(fault, t, acts_s_);
  return stop_active_ ? ServoStatus::kStopping : ServoStatus::kServoing;
}

const char* ServoLoop::encoder_fault(encoder::EncoderStatus status) noexcept {
  const char* fault = nullptr;
  if (encoder_->track_status() == detect::TrackStatus::detect_failed) fault = "detect-failed";
  if (status == encoder::EncoderStatus::ok) {
    coast_frames_ = 0;
  } else if (status == encoder::EncoderStatus::too_few_features && ++coast_frames_ <= 3) {
    // coasting on the prediction
  } else if (fault == nullptr) {
    fault = encoder::to_string(status);
  }
  if (!finite(encoder_->encoder().output().position_um)) fault = "non-finite";
  return fault;
}

ServoStatus ServoLoop::measure(ConstGrayView image, double t) noexcept {
  // The frame of the last period skipped has that period's time, but as its exposure's time
  // stamp gives it: off the loop's sum of periods by a rounding, or a camera clock's jitter.
  if (holding_ || stop_active_ || !std::isfinite(t) || t > last_t_s_ + 0.5 * period_s_) {
    return stop_active_ ? ServoStatus::kStopping : ServoStatus::kServoing;
  }
  const auto enc_status = encoder_->step(image, t);
  if (const char* fault = encoder_fault(enc_status); fault != nullptr) {
    stop(fault, last_t_s_);
  } else if (enc_status == encoder::EncoderStatus::ok) {
    skipped_in_row_ = 0;
  }
  return stop_active_ ? ServoStatus::kStopping : ServoStatus::kServoing;
}

ServoStatus ServoLoop::skip(double t) noexcept {
  acts_s_ = t + delay_s_;
  out_.detect_us = 0.0;
  out_.status = "skipped";
  out_.new_step = false;
  out_.servoed = false;
  out_.position_ok = false;
  if (holding_) return hold(t);  // the brake goes on
  // The encoder's prediction: its last measurement and the motion commanded since.
  const Vec2 predicted = encoder_->encoder().predict_um(t);
  out_.measured_um = predicted;
  out_.reference_um = predicted;
  const char* fault = nullptr;
  if (++skipped_in_row_ > config_.max_skipped_frames) fault = "frames-lost";
  if (!finite(predicted)) fault = "non-finite";
  last_meas_um_ = predicted;
  if (!stop_active_ && fault == nullptr) servo(predicted, t, false, fault);
  finish(fault, t, acts_s_);
  return stop_active_ ? ServoStatus::kStopping : ServoStatus::kServoing;
}

void ServoLoop::stop(const char* reason, double t) noexcept {
  out_.servoed = false;
  finish(reason, t, t);
}

Expected<ClosedLoopResult> run_closed_loop(const ClosedLoopConfig& cfg,
                                           const std::function<void(double)>& progress) {
  Error errors;
  const double T = 1.0 / cfg.scene.camera.fps;
  const double exposure = cfg.scene.camera.exposure_s;
  errors.merge(sim::validate(cfg.scene));
  errors.merge(sim::validate(cfg.stage));
  errors.merge(validate(cfg.control, T, exposure));
  if (!(cfg.duration_s > 0.0) || cfg.duration_s > 3600.0) {
    errors.add("simulate: duration = " + io::format_number(cfg.duration_s) +
               " s: must be in (0, 3600]");
  }
  if (!errors.empty()) return errors;
  auto camera_sim = sim::CameraSimulator::create(cfg.scene);
  if (!camera_sim) return camera_sim.error();
  auto stage = sim::XyStage::create(cfg.stage);
  if (!stage) return stage.error();
  auto loop = ServoLoop::create(cfg);
  if (!loop) return loop.error();
  const calib::TelecentricCamera& camera = loop->camera();
  const int W = cfg.scene.camera.width_px, H = cfg.scene.camera.height_px;
  const Vec2 pitch{cfg.scene.pattern.pitch_x_um, cfg.scene.pattern.pitch_y_um};
  const bool cv_mode = cfg.mode == LoopMode::kConstantVelocity;
  const double delay = loop->sample_to_force_delay_s();

  const auto frames = static_cast<std::size_t>(std::llround(cfg.duration_s / T));
  ClosedLoopResult out;
  out.frames.resize(frames);
  Image image(W, H);
  stage->reset();
  Vec2 force_prev{}, force{};
  // Figures.
  double enc_sum2 = 0.0, trk_sum2 = 0.0, trk_max = 0.0;
  std::size_t enc_n = 0, trk_n = 0;
  std::vector<double> detect_us, loop_us;
  detect_us.reserve(frames);
  loop_us.reserve(frames);
  double last_dx = std::numeric_limits<double>::quiet_NaN();  // nearest row feature's truth
  Vec2 target_true_um{};
  double last_progress = 0.0;
  const auto wall0 = Clock::now();

  for (std::size_t k = 0; k < frames; ++k) {
    const double t = static_cast<double>(k) * T;
    const Vec2 p_true = stage->position_um(), v_true = stage->velocity_um_s();
    FrameRecord& rec = out.frames[k];
    rec.t_s = t;
    rec.true_um = p_true;
    rec.velocity_um_s = v_true;
    rec.acceleration_um_s2 = stage->acceleration_um_s2();
    // A blur below 1e-3 px on an axis is dropped: it changes no grey level, and motion along
    // one axis only is the renderer's closed-form path (diagonal motion needs quadrature).
    Vec2 v_blur = v_true;
    if (std::abs(v_blur.x) * exposure < 1e-3 * cfg.scene.camera.um_per_px_x) v_blur.x = 0.0;
    if (std::abs(v_blur.y) * exposure < 1e-3 * cfg.scene.camera.um_per_px_y) v_blur.y = 0.0;
    camera_sim->render(p_true, v_blur, k, image.view());
    if (cfg.blind_from_s >= 0.0 && t >= cfg.blind_from_s) {
      std::fill(image.pixels().begin(), image.pixels().end(), std::uint8_t{0});
    }
    const auto c0 = Clock::now();
    loop->step(image.view(), t);
    const auto c2 = Clock::now();
    const ServoOutput& so = loop->output();
    rec.measured_um = so.measured_um;
    if (so.position_ok) {
      const Vec2 e = so.measured_um - p_true;
      enc_sum2 += dot(e, e);
      ++enc_n;
    } else {
      ++out.frames_lost;
    }
    if (so.new_step) {
      // A new step: where the stage must end for the target to be centred (exact truth).
      const Vec2 target_px = loop->stop_and_go().target_px();
      double best = 1e300;
      for (const auto& tr : camera_sim->truth()) {
        const double dd = norm(tr.centre_px - target_px);
        if (dd < best) {
          best = dd;
          target_true_um = p_true + camera.to_product(tr.centre_px);
        }
      }
      StepRecord sr;
      sr.start_s = t;
      sr.settle_ms = std::numeric_limits<double>::quiet_NaN();
      out.steps.push_back(std::move(sr));
    }
    force = so.force_n;
    rec.status = so.status;
    const Vec2 reference = so.servoed ? so.reference_um : rec.true_um;
    rec.reference_um = reference;
    rec.force_n = force;
    rec.detect_us = so.detect_us;
    rec.loop_us = std::chrono::duration<double, std::micro>(c2 - c0).count();
    detect_us.push_back(rec.detect_us);
    loop_us.push_back(rec.loop_us);
    // Figures from the truth.
    const double row_y_um = loop->row_y_um();
    if (cv_mode && !loop->stopping() && t >= cfg.skip_s) {
      const Vec2 e = reference - p_true;
      trk_sum2 += dot(e, e);
      trk_max = std::max(trk_max, norm(e));
      ++trk_n;
      // Feature crossings: the row feature nearest the centre changes side.
      double dx = std::numeric_limits<double>::quiet_NaN(), best = 1e300;
      for (const auto& tr : camera_sim->truth()) {
        const Vec2 d = camera.to_product(tr.centre_px);
        if (std::abs(p_true.y + d.y - row_y_um) > 0.5 * pitch.y) continue;
        if (std::abs(d.x) < best) {
          best = std::abs(d.x);
          dx = d.x;
        }
      }
      if (std::isfinite(last_dx) && std::isfinite(dx) && last_dx * dx <= 0.0 &&
          std::abs(last_dx - dx) < 0.5 * pitch.x && k > 0) {
        const double s = last_dx / (last_dx - dx);  // fraction of the frame since the last
        const double v0 = out.frames[k - 1].velocity_um_s.x;
        out.crossings.push_back({t - T + s * T, v0 + s * (v_true.x - v0)});
      }
      last_dx = dx;
    }
    if (!cv_mode && !out.steps.empty()) {
      StepRecord& sr = out.steps.back();
      const double err = norm(p_true - target_true_um);
      sr.t_ms.push_back((t - sr.start_s) * 1e3);
      sr.error_um.push_back(err);
    }
    // The stage: the previous force until this frame's acts, then this one (ZOH).
    stage->step(force_prev, delay);
    stage->step(force, T - delay);
    force_prev = force;
    if (progress && t - last_progress >= 1.0) {
      last_progress = t;
      progress(t);
    }
  }
  out.faults = loop->faults();
  if (loop->first_fault() != nullptr) {
    out.first_fault = std::string(loop->first_fault()) +
                      " at t = " + io::format_number(loop->first_fault_t_s()) + " s";
  }
  out.tracked_frames = loop->frame_encoder().tracking().tracked_frames();
  out.full_detections = loop->frame_encoder().tracking().full_detections();
  out.wall_s = std::chrono::duration<double>(Clock::now() - wall0).count();
  if (enc_n > 0) out.encoder_error_um_rms = std::sqrt(enc_sum2 / static_cast<double>(enc_n));
  if (cv_mode && trk_n > 0) {
    out.tracking_error_um_rms = std::sqrt(trk_sum2 / static_cast<double>(trk_n));
    out.tracking_error_um_max = trk_max;
  }
  if (cv_mode && !out.crossings.empty()) {
    double worst = 0.0;
    for (const auto& c : out.crossings) {
      worst = std::max(worst, std::abs(c.velocity_um_s - cfg.velocity_um_s) /
                                  std::abs(cfg.velocity_um_s) * 100.0);
    }
    out.feature_velocity_error_pct_max = worst;
  }
  if (!cv_mode) {
    std::vector<double> settle;
    for (std::size_t i = 0; i + 1 < out.steps.size(); ++i) {  // completed steps only
      StepRecord& sr = out.steps[i];
      double last_out = -1.0;
      for (std::size_t j = 0; j < sr.t_ms.size(); ++j) {
        if (sr.error_um[j] > cfg.settle_band_um) last_out = sr.t_ms[j];
      }
      if (last_out + 1.0 < (sr.t_ms.empty() ? 0.0 : sr.t_ms.back())) {
        sr.settle_ms = last_out + 1.0;  // the first frame inside the band for good
        settle.push_back(sr.settle_ms);
      }
    }
    if (!settle.empty()) out.settle_ms_p50 = percentile(settle, 0.5);
  }
  out.detect_us_p50 = percentile(detect_us, 0.5);
  out.detect_us_p99 = percentile(detect_us, 0.99);
  out.loop_latency_us_p50 = percentile(loop_us, 0.5);
  out.loop_latency_us_p99 = percentile(loop_us, 0.99);
  out.loop_latency_us_max =
      loop_us.empty() ? 0.0 : *std::max_element(loop_us.begin(), loop_us.end());
  return out;
}

}  // namespace kiloservo::control
