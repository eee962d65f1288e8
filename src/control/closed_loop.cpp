// SPDX-License-Identifier: MIT
#include "kiloservo/control/closed_loop.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "kiloservo/control/constant_velocity.hpp"
#include "kiloservo/control/pid.hpp"
#include "kiloservo/control/stop_and_go.hpp"
#include "kiloservo/core/image.hpp"
#include "kiloservo/encoder/frame_encoder.hpp"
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

// The controlled stop: brake the last known velocity open loop, then no force.
struct SafeStop {
  bool active = false;
  Vec2 velocity_um_s;  // the model's estimate, integrated down
  Vec2 force(const FeedForwardModel& mx, const FeedForwardModel& my, double decel_m_s2,
             double dt_s) {
    Vec2 f;
    double* v[2] = {&velocity_um_s.x, &velocity_um_s.y};
    double* out[2] = {&f.x, &f.y};
    const FeedForwardModel* m[2] = {&mx, &my};
    for (int i = 0; i < 2; ++i) {
      const double vel = *v[i] * 1e-6;
      if (std::abs(vel) < 1e-6) {
        *v[i] = 0.0;
        continue;
      }
      const double a = -std::copysign(std::min(decel_m_s2, std::abs(vel) / dt_s), vel);
      // Friction already brakes: the motor adds only what the deceleration needs beyond it.
      const double friction =
          m[i]->viscous_n_s_per_m * vel + m[i]->coulomb_n * std::tanh(vel / 5e-5);
      double force = m[i]->mass_kg * a + friction;
      if (force * vel > 0.0) force = 0.0;  // never push along the motion
      *out[i] = force;
      *v[i] = (vel + (force - friction) / m[i]->mass_kg * dt_s) * 1e6;
      if (*v[i] * vel < 0.0) *v[i] = 0.0;
    }
    return f;
  }
};

}  // namespace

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
  const calib::CameraParams params = sim::camera_params(cfg.scene.camera);
  auto camera = calib::TelecentricCamera::create(params);
  if (!camera) return camera.error();
  encoder::FrameEncoderConfig fec;
  fec.encoder.pitch_x_um = cfg.scene.pattern.pitch_x_um;
  fec.encoder.pitch_y_um = cfg.scene.pattern.pitch_y_um;
  const int W = cfg.scene.camera.width_px, H = cfg.scene.camera.height_px;
  auto frame_encoder = encoder::FrameEncoder::create(fec, *camera, W, H);
  if (!frame_encoder) return frame_encoder.error();
  auto sg = StopAndGo::create(stop_and_go_config(cfg.control, params, T, exposure));
  if (!sg) return sg.error();
  ConstantVelocityConfig cvc;
  cvc.v_desired_um_s = cfg.velocity_um_s;
  cvc.horizon = cfg.control.horizon;
  cvc.run_up_s = cfg.control.run_up_s;
  const double delay = sample_to_force_delay_s(cfg.control, exposure);
  cvc.feedforward_lead_s = delay + 0.5 * T;
  auto cv = ConstantVelocity::create(cvc);
  if (!cv) return cv.error();

  const FeedForwardModel mx = feedforward_model(cfg.stage.x), my = feedforward_model(cfg.stage.y);
  AxisController ax(tune(cfg.control, cfg.stage.x), mx, T, cfg.control.feedforward);
  AxisController ay(tune(cfg.control, cfg.stage.y), my, T, cfg.control.feedforward);
  const Vec2 pitch{cfg.scene.pattern.pitch_x_um, cfg.scene.pattern.pitch_y_um};
  const bool cv_mode = cfg.mode == LoopMode::kConstantVelocity;

  const auto frames = static_cast<std::size_t>(std::llround(cfg.duration_s / T));
  ClosedLoopResult out;
  out.frames.resize(frames);
  Image image(W, H);
  std::vector<RowFeature> row;
  row.reserve(64);
  const std::size_t horizon = static_cast<std::size_t>(cfg.control.horizon);
  stage->reset();
  frame_encoder->home({0.0, 0.0}, {0.0, 0.0});
  Vec2 force_prev{}, force{};
  SafeStop stop;
  double row_y_um = std::numeric_limits<double>::quiet_NaN();
  double leading_x_um = -std::numeric_limits<double>::infinity();
  int coast_frames = 0;
  bool started = false;
  // Figures.
  double enc_sum2 = 0.0, trk_sum2 = 0.0, trk_max = 0.0;
  std::size_t enc_n = 0, trk_n = 0;
  std::vector<double> detect_us, loop_us;
  detect_us.reserve(frames);
  loop_us.reserve(frames);
  double last_dx = std::numeric_limits<double>::quiet_NaN();  // nearest row feature's truth
  Vec2 target_true_um{};
  std::uint64_t steps_seen = 0;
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
    const auto enc_status = frame_encoder->step(image.view(), t);
    const auto c1 = Clock::now();
    const auto& eo = frame_encoder->encoder().output();
    const auto features = frame_encoder->tracking().features();
    rec.measured_um = eo.position_um;
    const char* fault = nullptr;
    if (frame_encoder->track_status() == detect::TrackStatus::detect_failed)
      fault = "detect-failed";
    if (enc_status == encoder::EncoderStatus::ok) {
      coast_frames = 0;
      const Vec2 e = eo.position_um - p_true;
      enc_sum2 += dot(e, e);
      ++enc_n;
    } else {
      ++out.frames_lost;
      if (enc_status == encoder::EncoderStatus::too_few_features && ++coast_frames <= 3) {
        // coasting on the prediction
      } else if (fault == nullptr) {
        fault = encoder::to_string(enc_status);
      }
    }
    if (!finite(eo.position_um)) fault = "non-finite";
    Vec2 reference = rec.true_um;
    if (!stop.active && fault == nullptr) {
      const Vec2 meas = eo.position_um;
      if (cv_mode) {
        // The row's features in stage coordinates: where the stage puts the camera centre on them.
        row.clear();
        if (std::isnan(row_y_um)) {
          double best = 1e300;
          for (const auto& f : features) {
            const Vec2 d = camera->to_product(f.centre_px);
            if (std::abs(d.y) < best) {
              best = std::abs(d.y);
              row_y_um = meas.y + d.y;
            }
          }
        }
        double lead = -std::numeric_limits<double>::infinity();
        for (const auto& f : features) {
          const Vec2 d = camera->to_product(f.centre_px);
          const Vec2 s = meas + d;
          if (std::abs(s.y - row_y_um) > 0.5 * pitch.y) continue;
          row.push_back({s.x, s.y});
          lead = std::max(lead, s.x * (cfg.velocity_um_s > 0 ? 1.0 : -1.0));
        }
        // Beyond the view: the lattice (the calibration's pitch) from the farthest one seen.
        if (!row.empty()) {
          const RowFeature far = *std::max_element(row.begin(), row.end(), [&](auto a, auto b) {
            return a.x_um * cfg.velocity_um_s < b.x_um * cfg.velocity_um_s;
          });
          const double step = std::copysign(pitch.x, cfg.velocity_um_s);
          for (std::size_t i = 1; i <= horizon; ++i) {
            row.push_back({far.x_um + static_cast<double>(i) * step, far.y_um});
          }
        }
        const bool entered = lead > leading_x_um + 0.5 * pitch.x;
        if (entered) leading_x_um = lead;
        if (!started) {
          cv->start(t + delay, meas, row);
          started = true;
        }
        const auto s = cv->step(t, row, entered);
        if (row.empty() && !cv->running_up()) fault = "row-lost";
        if (s == ConstantVelocityStatus::kBeyondPlan || s == ConstantVelocityStatus::kNonFinite) {
          fault = to_string(s);
        }
        const auto& rx = cv->reference_x();
        const auto& ry = cv->reference_y();
        const auto& fx = cv->feedforward_x();
        const auto& fy = cv->feedforward_y();
        reference = {rx.q, ry.q};
        ax.step(rx.q - meas.x, fx.v, fx.a);
        ay.step(ry.q - meas.y, fy.v, fy.a);
      } else {
        const auto s = sg->step(t, features);
        if (is_fault(s)) fault = to_string(s);
        reference = meas + sg->error_um();
        ax.step(sg->error_um().x, sg->v_ref_um_s().x, sg->a_ref_um_s2().x);
        ay.step(sg->error_um().y, sg->v_ref_um_s().y, sg->a_ref_um_s2().y);
        if (fault == nullptr && sg->steps() != steps_seen) {
          // A new step: where the stage must end for the target to be centred (exact truth).
          steps_seen = sg->steps();
          const Vec2 target_px = sg->target_px();
          double best = 1e300;
          for (const auto& tr : camera_sim->truth()) {
            const double dd = norm(tr.centre_px - target_px);
            if (dd < best) {
              best = dd;
              target_true_um = p_true + camera->to_product(tr.centre_px);
            }
          }
          StepRecord sr;
          sr.start_s = t;
          sr.settle_ms = std::numeric_limits<double>::quiet_NaN();
          out.steps.push_back(std::move(sr));
        }
      }
      force = {ax.force_n(), ay.force_n()};
      if (!finite(force)) fault = "non-finite";
    }
    if (fault != nullptr && !stop.active) {
      stop.active = true;
      stop.velocity_um_s = finite(eo.velocity_um_s) ? eo.velocity_um_s : Vec2{};
      ++out.faults;
      if (out.first_fault.empty()) {
        out.first_fault = std::string(fault) + " at t = " + io::format_number(t) + " s";
      }
    }
    if (stop.active) {
      force = stop.force(mx, my, cfg.control.stop_decel_m_s2, T);
      rec.status = fault != nullptr ? fault : "stopped";
    } else {
      rec.status = "ok";
    }
    const auto c2 = Clock::now();
    rec.reference_um = reference;
    rec.force_n = force;
    rec.detect_us = std::chrono::duration<double, std::micro>(c1 - c0).count();
    rec.loop_us = std::chrono::duration<double, std::micro>(c2 - c0).count();
    detect_us.push_back(rec.detect_us);
    loop_us.push_back(rec.loop_us);
    // Figures from the truth.
    if (cv_mode && !stop.active && t >= cfg.skip_s) {
      const Vec2 e = reference - p_true;
      trk_sum2 += dot(e, e);
      trk_max = std::max(trk_max, norm(e));
      ++trk_n;
      // Feature crossings: the row feature nearest the centre changes side.
      double dx = std::numeric_limits<double>::quiet_NaN(), best = 1e300;
      for (const auto& tr : camera_sim->truth()) {
        const Vec2 d = camera->to_product(tr.centre_px);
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
