// SPDX-License-Identifier: MIT
#include "kiloservo/runtime/runtime.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <thread>
#include <vector>

#include "kiloservo/core/spsc_ring.hpp"
#include "kiloservo/io/config_schema.hpp"
#include "kiloservo/runtime/host_steal.hpp"

namespace kiloservo::runtime {
namespace {

using camera::FrameStatus;
using camera::host_now_s;

struct LogRecord {
  control::FrameRecord rec;
  double arrival_us = 0.0;   // buffer arrival → command
  double exposure_us = 0.0;  // exposure → command
  bool stepped = false;      // a whole frame went through the encoder
  bool truth = false;
  bool servoed = false;
  bool position_ok = false;
  bool frame = true;      // false: a brake command from the host clock (no frame)
  bool tracking = false;  // in the tracking figures: servoed skip_s after the (re)start
};

LatencyFigures figures(std::vector<double> v) {
  LatencyFigures f;
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return std::isnan(x); }), v.end());
  if (v.empty()) return f;
  std::sort(v.begin(), v.end());
  auto at = [&](double p) {
    const auto i = static_cast<std::size_t>(std::ceil(p * static_cast<double>(v.size()))) - 1;
    return v[std::min(i, v.size() - 1)];
  };
  f.p50_us = at(0.5);
  f.p99_us = at(0.99);
  f.max_us = v.back();
  return f;
}

bool at_rest(Vec2 f) { return f.x == 0.0 && f.y == 0.0; }

}  // namespace

Expected<RuntimeResult> run_runtime(const RuntimeConfig& cfg, camera::FrameSource& source,
                                    sim::LiveStage* stage, const camera::TruthSource* truth,
                                    const std::atomic<bool>* interrupt) {
  Error errors;
  if (!(cfg.duration_s > 0.0) || cfg.duration_s > 86400.0) {
    errors.add("run: duration " + std::to_string(cfg.duration_s) + " s: must be in (0, 86400]");
  }
  if (!(cfg.watchdog_periods >= 1.0) || cfg.watchdog_periods > 3.0) {
    errors.add("run: watchdog " + std::to_string(cfg.watchdog_periods) +
               " frame periods: must be in [1, 3] (a lost camera stops the stage within three)");
  }
  if (!(cfg.hold_s >= 0.0) || cfg.hold_s > 1.0) {
    errors.add(
        "run: hold " + std::to_string(cfg.hold_s) +
        " s: must be in [0, 1] (a stalled camera's frames back within this are re-acquired)");
  }
  if (cfg.log_capacity < 16) errors.add("run: log capacity must be at least 16 records");
  control::ClosedLoopConfig loop_config = cfg.loop;
  loop_config.forces_act = stage != nullptr;  // no drive: the forces are logged, not applied
  auto servo = control::ServoLoop::create(loop_config);
  if (!servo) errors.merge(servo.error());
  if (!errors.empty()) return errors;
  const double T = 1.0 / cfg.loop.scene.camera.fps;
  const bool cv_mode = cfg.loop.mode == control::LoopMode::kConstantVelocity;
  const double nan = std::numeric_limits<double>::quiet_NaN();

  RuntimeResult res;
  SpscRing<LogRecord> ring(cfg.log_capacity);
  std::atomic<bool> logging_done{false};
  std::vector<LogRecord> records;
  records.reserve(static_cast<std::size_t>(cfg.duration_s / T * 1.05) + 4096);
  std::thread logger([&] {
    LogRecord r;
    for (;;) {
      bool any = false;
      while (ring.pop(r)) {
        records.push_back(r);
        any = true;
      }
      if (!any) {
        if (logging_done.load(std::memory_order_acquire)) {
          while (ring.pop(r)) records.push_back(r);
          return;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
    }
  });
  res.realtime = apply_realtime(cfg.realtime);

  if (stage != nullptr) stage->reset(host_now_s());
  const std::optional<CpuTimes> cpu_at_start = read_cpu_times();
  if (auto s = source.start(); !s) {
    logging_done.store(true, std::memory_order_release);
    logger.join();
    return s.error();
  }
  camera::Frame frame;
  // Warm-up: a live stream's first frames come irregularly (sockets, buffers, the camera's own
  // start). Servoing starts once `warmup_frames` frames in a row came within 1.5 periods each;
  // the stage is at rest meanwhile. A recorded source is servoed from its first frame. A camera
  // that sends nothing is given first_frame_timeout_s, one that streams settle_timeout_s.
  if (source.live()) {
    const double start = host_now_s();
    bool any = false;
    int steady = 0;
    double previous = -1.0;
    while (steady < cfg.warmup_frames) {
      const double left =
          start + (any ? cfg.settle_timeout_s : cfg.first_frame_timeout_s) - host_now_s();
      if (left <= 0.0 || (interrupt != nullptr && interrupt->load())) break;
      const FrameStatus st = source.next(frame, std::min(left, 0.5));
      if (st == FrameStatus::kClosed) break;
      if (st == FrameStatus::kTimeout) continue;
      any = true;
      const bool regular = previous >= 0.0 && frame.arrival_s - previous < 1.5 * T &&
                           frame.missed_before == 0 && st == FrameStatus::kOk;
      steady = regular ? steady + 1 : 0;
      previous = frame.arrival_s;
      if (st == FrameStatus::kOk) servo->rehearse(frame.image);  // warm caches for the first frames
      source.release();
    }
    if (steady < cfg.warmup_frames) {
      source.stop();
      logging_done.store(true, std::memory_order_release);
      logger.join();
      // On a virtual machine the likely cause may be the host's: say how much it took.
      const std::optional<double> steal = steal_pct(cpu_at_start, read_cpu_times());
      return Error("camera: the stream did not settle within " +
                   io::format_number(any ? cfg.settle_timeout_s : cfg.first_frame_timeout_s) +
                   " s (" + std::to_string(cfg.warmup_frames) +
                   " frames in a row within 1.5 frame periods each): is the camera streaming at " +
                   io::format_number(cfg.loop.scene.camera.fps) + " fps?" +
                   (steal && *steal >= 1.0 ? " (the hypervisor took " +
                                                 io::format_number(std::round(*steal * 10) / 10) +
                                                 " % of the CPU time meanwhile)"
                                           : ""));
    }
  }
  const auto wall0 = std::chrono::steady_clock::now();
  // The detections of the servoed frames: the warm-up's rehearsals ran the detector too.
  const detect::TrackingWorkspace& detections = servo->frame_encoder().tracking();
  const std::uint64_t tracked_before = detections.tracked_frames();
  const std::uint64_t full_before = detections.full_detections();
  bool have_first = false;
  double t0 = 0.0, last_t = 0.0, last_arrival = host_now_s();
  std::uint64_t last_id = 0;
  double first_exposure = 0.0, last_exposure = 0.0;
  std::uint64_t id_span = 0, dropped = 0;
  int rest_frames = 0;
  enum class End {
    kDuration,
    kCamera,
    kStamp,
    kRecording,
    kInterrupt,
    kFault
  } end = End::kDuration;
  bool stamp_jumped = false;    // a frame came stamped after its arrival (see below)
  double stamp_ahead_ms = 0.0;  // by how much
  std::uint64_t stamp_id = 0;
  auto push = [&](const LogRecord& r) {
    if (!ring.push(r)) ++dropped;
  };
  // A command without a frame (a period skipped on time, a brake tick): no truth, no latency.
  auto log_frameless = [&](double t, const control::ServoOutput& so) {
    LogRecord r;
    r.rec.t_s = t;
    r.rec.true_um = r.rec.velocity_um_s = r.rec.acceleration_um_s2 = {nan, nan};
    r.rec.measured_um = so.measured_um;
    r.rec.reference_um = so.servoed ? so.reference_um : so.measured_um;
    r.rec.force_n = so.force_n;
    r.rec.loop_us = nan;
    r.rec.status = so.status;
    r.arrival_us = r.exposure_us = nan;
    r.frame = false;
    push(r);
  };

  double next_tick = 0.0;    // while braking without frames: the next brake command
  double stall_from = -1.0;  // the arrival before a silence (negative: none)
  // The stage's drive takes each force from `earliest` or when it is sent, whichever is later,
  // and never before the force sent before it; the encoder predicts that force's motion from then.
  double last_apply = -std::numeric_limits<double>::infinity();
  // A brake's force ends where it stops the stage (ServoOutput::force_for_s).
  const auto send = [&](const control::ServoOutput& so, double earliest) {
    if (stage == nullptr) return;
    last_apply = std::max({host_now_s(), earliest, last_apply});
    stage->command(so.force_n, last_apply, so.force_for_s);
    servo->applied(last_apply - t0);
  };
  double grace_until = -1.0;     // after the loop thread itself stalled: the camera's one period
  bool skipped_on_time = false;  // the last period handled was skipped on time (no frame yet)
  bool relock_failed = false, late = false;
  double relock_stall_ms = 0.0;
  double run_up_from = 0.0;
  std::uint64_t resumes_seen = 0;
  for (;;) {
    if (interrupt != nullptr && interrupt->load(std::memory_order_relaxed) && !servo->stopping()) {
      servo->stop("interrupted", last_t);
      end = End::kInterrupt;
    }
    // The next period's frame is due when its force should act, the design delay after its
    // exposure (a fifth of a period of grace): past that, the period is skipped on time, the
    // controllers running on the prediction and the force going out, and that frame, if it still
    // comes, only gives the encoder its measurement (the controllers run once a period). Waiting
    // for it instead held the force before it for two periods when the camera never made the frame:
    // mid-move in stop-and-go, a 14 µm overshoot and a step that timed out.
    // Only as many in a row as the loop bridges: then it waits for the frame, and a silence is
    // the watchdog's, a stall braked and resumed. (It skipped on before: after a frame handed
    // over 2.5 periods late, a host holding up the camera and the loop, the next periods were
    // due at once, and the fourth skip, the frames-lost fault and a stop, came before the
    // watchdog, which counts from that frame's arrival.)
    const bool skip_due = have_first && stall_from < 0.0 && grace_until < 0.0 &&
                          !servo->stopping() && !servo->holding() && !servo->skip_would_fault();
    const double skip_at = t0 + last_t + T + servo->sample_to_force_delay_s() + 0.2 * T;
    const double watchdog = last_arrival + cfg.watchdog_periods * T;
    const double deadline = stall_from >= 0.0    ? next_tick
                            : grace_until >= 0.0 ? grace_until
                            : skip_due           ? std::min(skip_at, watchdog)
                                                 : watchdog;
    const double timeout =
        have_first ? std::max(0.0, deadline - host_now_s()) : cfg.first_frame_timeout_s;
    const FrameStatus status = source.next(frame, timeout);
    const double got = host_now_s();
    if (status == FrameStatus::kClosed && !source.live() && have_first) {
      if (end == End::kDuration) end = End::kRecording;  // its last frame played
      break;
    }
    if (status == FrameStatus::kClosed || (status == FrameStatus::kTimeout && !have_first)) {
      if (end == End::kDuration) end = End::kCamera;
      break;
    }
    if (status == FrameStatus::kTimeout) {
      // The wait itself overslept: the loop thread was not running (a host or hypervisor
      // stall), and a camera on the same host was stalled with it. It gets one period to send
      // its next frame before the brake: a brake is a stop and a run-up, and its commanded
      // motion widens the encoder's uncertainty for the re-acquisition.
      if (stall_from < 0.0 && grace_until < 0.0 && got - deadline > T) {
        ++res.loop_stalls;
        grace_until = got + T;
        continue;
      }
      if (skip_due && got < watchdog) {
        const double ts = last_t + T;
        servo->skip(ts);
        const control::ServoOutput& so = servo->output();
        send(so, t0 + ts + servo->sample_to_force_delay_s());
        ++res.periods_skipped;
        skipped_on_time = true;
        log_frameless(ts, so);
        last_t = ts;
        continue;
      }
      // No frame for watchdog_periods (or one more period of a hold): brake now.
      if (stall_from < 0.0) {
        stall_from = last_arrival;
        ++res.camera_stalls;
      }
      if (got - last_arrival > cfg.hold_s) {
        if (end == End::kDuration) end = End::kCamera;
        break;
      }
      const double t = std::max(got - t0, last_t + 1e-6);
      servo->hold(t);
      const control::ServoOutput& so = servo->output();
      send(so, -std::numeric_limits<double>::infinity());  // the brake acts at once
      ++res.hold_ticks;
      next_tick = got + T;
      log_frameless(t, so);
      last_t = t;
      skipped_on_time = false;
      if (servo->stopping()) {
        rest_frames = at_rest(so.force_n) ? rest_frames + 1 : 0;
        if (rest_frames >= 5) break;
      }
      continue;
    }
    const bool graced = grace_until >= 0.0;  // that stall is counted already
    grace_until = -1.0;
    // A frame handed over more than two periods after it arrived: the loop thread was stalled.
    const bool late_now = got - frame.arrival_s > 2.0 * T;
    if (late_now && !late && !graced) ++res.loop_stalls;
    late = late_now;
    double stall_ms = 0.0;
    if (stall_from >= 0.0) {
      stall_ms = (frame.arrival_s - stall_from) * 1e3;
      res.stall_ms_max = std::max(res.stall_ms_max, stall_ms);
      stall_from = -1.0;
    }
    camera::ExposureTruth tr;
    const bool known = truth != nullptr && truth->truth(frame.frame_id, tr);
    const double exposure = known ? tr.exposure_s : frame.exposure_s;
    // A frame cannot arrive before its exposure. One stamped more than a period after it came
    // has a time stamp that jumped (the camera's clock; the virtual camera's, Aravis' fake one,
    // counts and stamps its frames on the host's real-time clock), and neither its time nor its id
    // gap can be trusted: the run ends as for a camera gone, braked on the host clock. (Taken at
    // its word, a frame stamped 106 ms ahead, its id 108 ahead, was 107 frames lost, and the
    // stop's brake, dated from its time, held its first force for the 95 ms that followed.)
    if (exposure > frame.arrival_s + T) {
      stamp_jumped = true;
      stamp_ahead_ms = (exposure - frame.arrival_s) * 1e3;
      stamp_id = frame.frame_id;
      source.release();
      if (end == End::kDuration) end = End::kStamp;
      break;
    }
    const bool after_first = have_first;
    if (!have_first) {
      have_first = true;
      t0 = exposure;
      first_exposure = exposure;
    } else {
      id_span += frame.missed_before + 1;
    }
    // A camera that stalled may deliver a late frame and then none exposed meanwhile: the gap
    // between exposures, not only the silence before an arrival, is what the encoder bridges.
    const double exposure_gap_ms = after_first ? (exposure - last_exposure) * 1e3 : 0.0;
    last_id = frame.frame_id;
    last_exposure = exposure;
    last_arrival = frame.arrival_s;
    const double t = exposure - t0;
    if (after_first && skipped_on_time && t < last_t + 0.5 * T) {  // its period was skipped
      ++res.frames_too_late;
      res.frames_missed += frame.missed_before;
      if (status == FrameStatus::kOk) {
        servo->measure(frame.image, t);  // the encoder's measurement, not the controllers again
        ++res.frames_complete;
      } else {
        ++res.frames_incomplete;
      }
      source.release();
      continue;
    }
    // Frames that never arrived: predicted across (ServoLoop counts them against its limit).
    const auto max_skip = static_cast<std::uint64_t>(cfg.loop.max_skipped_frames) + 1;
    // (Not before the last command: a stall's brake commands already covered those periods.)
    for (std::uint64_t i = std::min(frame.missed_before, max_skip); i >= 1; --i) {
      const double ti = t - static_cast<double>(i) * T;
      if (ti > last_t) servo->skip(ti);
    }
    res.frames_missed += frame.missed_before;
    if (status == FrameStatus::kOk) {
      servo->step(frame.image, t, host_now_s() - t0);  // a late frame's force acts from now
      ++res.frames_complete;
    } else {
      servo->skip(t);
      ++res.frames_incomplete;
    }
    const control::ServoOutput& so = servo->output();
    const double tc = host_now_s();
    // The drive latches the force at the design delay after the exposure (what the controller
    // and its feed-forward are tuned for), or when it comes if that is later (a frame handled
    // late).
    send(so, t0 + t + servo->sample_to_force_delay_s());
    source.release();
    if (stall_ms > 0.0 && servo->stopping() && servo->first_fault() != nullptr &&
        end == End::kDuration && !relock_failed) {
      relock_failed = true;  // the frame that ended a stall could not be matched unambiguously
      relock_stall_ms = std::max(stall_ms, exposure_gap_ms);
    }
    LogRecord r;
    r.rec.t_s = t;
    r.rec.true_um = known ? tr.stage_um : Vec2{nan, nan};
    r.rec.velocity_um_s = known ? tr.velocity_um_s : Vec2{nan, nan};
    r.rec.acceleration_um_s2 = {nan, nan};
    r.rec.measured_um = so.measured_um;
    r.rec.reference_um = so.servoed ? so.reference_um : so.measured_um;
    r.rec.force_n = so.force_n;
    r.rec.detect_us = so.detect_us;
    r.rec.loop_us = (tc - got) * 1e6;
    r.rec.status = so.status;
    r.arrival_us = (tc - frame.arrival_s) * 1e6;
    r.exposure_us = (tc - exposure) * 1e6;
    r.stepped = status == FrameStatus::kOk;
    r.truth = known;
    r.servoed = so.servoed && !servo->stopping();
    // The tracking figures leave out the run-up: skip_s after the start and after each resume.
    if (servo->resumed() != resumes_seen) {
      resumes_seen = servo->resumed();
      run_up_from = t;
    }
    r.tracking = t >= run_up_from + cfg.loop.skip_s;
    r.position_ok = so.position_ok;
    if (tc - exposure > T) ++res.deadline_misses;
    push(r);
    last_t = t;
    skipped_on_time = false;
    if (servo->stopping()) {
      if (end == End::kDuration && servo->first_fault() != nullptr) end = End::kFault;
      rest_frames = at_rest(so.force_n) ? rest_frames + 1 : 0;
      if (rest_frames >= 5) break;
    } else if (t >= cfg.duration_s) {
      break;
    }
  }
  // What the stop did: with no drive, nothing moved.
  const char* stopped = stage != nullptr ? "the stage was stopped" : "the loop stopped (no drive)";
  // No more frames (the camera is gone) but the stage may be moving: the controlled stop on
  // the host clock, one command per frame period.
  // A camera whose time stamps jumped, likewise, from its last frame that could be trusted (and
  // so too a stop under way when that frame came: its frames' times can no longer be trusted).
  if (end == End::kCamera || stamp_jumped) {
    const char* fault = end == End::kCamera ? "camera-lost" : "time-stamp-jump";
    const double since_ms = (host_now_s() - last_arrival) * 1e3;
    servo->stop(fault, last_t);
    send(servo->output(), -std::numeric_limits<double>::infinity());  // the brake acts at once
    char wd[32];
    std::snprintf(wd, sizeof wd, "%.3g", cfg.watchdog_periods);
    if (end == End::kStamp) {
      char ahead[32];
      std::snprintf(ahead, sizeof ahead, "%.4g", stamp_ahead_ms);
      res.stop_reason = "camera: frame " + std::to_string(stamp_id) + " was stamped " + ahead +
                        " ms after it arrived: its clock jumped; " +
                        (stage != nullptr ? "the stage was braked and stopped" : stopped);
    } else if (end == End::kCamera) {
      res.stop_reason =
          have_first
              ? "camera: no frame for " + std::to_string(since_ms).substr(0, 5) +
                    " ms after frame " + std::to_string(last_id) +
                    ": it disappeared (silent beyond the " +
                    std::to_string(static_cast<int>(std::lround(cfg.hold_s * 1e3))) +
                    " ms hold); " +
                    (stage != nullptr ? "the stage was braked from " + std::string(wd) +
                                            " frame periods on and stopped"
                                      : std::string(stopped))
              : "camera: no first frame within " + std::to_string(cfg.first_frame_timeout_s) + " s";
    }
    double t = last_t;
    for (int i = 0; i < 20000; ++i) {
      std::this_thread::sleep_for(std::chrono::duration<double>(T));
      t += T;
      servo->stop(fault, t);
      send(servo->output(), -std::numeric_limits<double>::infinity());
      rest_frames = at_rest(servo->output().force_n) ? rest_frames + 1 : 0;
      if (rest_frames >= 5) break;
    }
  }
  if (end == End::kRecording) {
    res.stop_reason = "the recording ended: its " + std::to_string(id_span + 1) + " frames played";
  } else if (end == End::kInterrupt) {
    res.stop_reason = std::string("interrupted: ") + stopped;
  } else if (end == End::kFault && relock_failed) {
    res.stop_reason = "camera: stalled " + std::to_string(relock_stall_ms).substr(0, 5) +
                      " ms; the position could not be re-acquired after it (" +
                      servo->first_fault() + " at t = " + std::to_string(servo->first_fault_t_s()) +
                      " s): " + (stage != nullptr ? "the stage was braked and stopped" : stopped);
  } else if (end == End::kFault) {
    res.stop_reason = std::string("fault: ") + servo->first_fault() +
                      " at t = " + std::to_string(servo->first_fault_t_s()) + " s: " + stopped;
  }
  res.stalls_resumed = servo->resumed();
  source.stop();
  res.host_steal_pct = steal_pct(cpu_at_start, read_cpu_times());
  logging_done.store(true, std::memory_order_release);
  logger.join();
  res.log_dropped = dropped;

  // The report.
  res.frames_expected = have_first ? id_span + 1 : 0;
  res.frame_rate_fps = last_exposure > first_exposure
                           ? static_cast<double>(id_span) / (last_exposure - first_exposure)
                           : 0.0;
  control::ClosedLoopResult& out = res.loop;
  out.frames.reserve(records.size());
  std::vector<double> detect_us, arrival_us, exposure_us, processing_us;
  double enc_sum2 = 0.0, trk_sum2 = 0.0, trk_max = 0.0, vel_max = 0.0;
  std::size_t enc_n = 0, trk_n = 0, vel_n = 0;
  for (const auto& r : records) {
    out.frames.push_back(r.rec);
    if (r.frame && !r.position_ok) ++out.frames_lost;
    arrival_us.push_back(r.arrival_us);
    exposure_us.push_back(r.exposure_us);
    processing_us.push_back(r.rec.loop_us);
    if (r.stepped) detect_us.push_back(r.rec.detect_us);
    if (r.truth) res.truth_known = true;
    if (r.truth && r.position_ok) {
      const Vec2 e = r.rec.measured_um - r.rec.true_um;
      enc_sum2 += dot(e, e);
      ++enc_n;
    }
    if (cv_mode && r.truth && r.servoed && r.tracking) {
      const Vec2 e = r.rec.reference_um - r.rec.true_um;
      trk_sum2 += dot(e, e);
      trk_max = std::max(trk_max, norm(e));
      ++trk_n;
      vel_max = std::max(vel_max, std::abs(r.rec.velocity_um_s.x - cfg.loop.velocity_um_s) /
                                      std::abs(cfg.loop.velocity_um_s) * 100.0);
      ++vel_n;
    }
  }
  out.faults = servo->faults();
  if (servo->first_fault() != nullptr) {
    out.first_fault = std::string(servo->first_fault()) +
                      " at t = " + std::to_string(servo->first_fault_t_s()) + " s";
  }
  if (enc_n > 0) out.encoder_error_um_rms = std::sqrt(enc_sum2 / static_cast<double>(enc_n));
  if (trk_n > 0) {
    out.tracking_error_um_rms = std::sqrt(trk_sum2 / static_cast<double>(trk_n));
    out.tracking_error_um_max = trk_max;
  }
  if (vel_n > 0) out.feature_velocity_error_pct_max = vel_max;
  const LatencyFigures det = figures(detect_us);
  out.detect_us_p50 = det.p50_us;
  out.detect_us_p99 = det.p99_us;
  res.arrival_to_command_us = arrival_us;
  res.exposure_to_command_us = exposure_us;
  res.arrival_to_command = figures(arrival_us);
  res.exposure_to_command = figures(exposure_us);
  res.processing = figures(processing_us);
  out.loop_latency_us_p50 = res.arrival_to_command.p50_us;
  out.loop_latency_us_p99 = res.arrival_to_command.p99_us;
  out.loop_latency_us_max = res.arrival_to_command.max_us;
  out.tracked_frames = detections.tracked_frames() - tracked_before;
  out.full_detections = detections.full_detections() - full_before;
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return res;
}

}  // namespace kiloservo::runtime
