// SPDX-License-Identifier: MIT
// run_runtime() in its parts: the run's settings checked, the log (a ring and its thread), the
// warm-up, the loop (Loop: one wait for a frame and what follows per turn, then the end of the
// run), and the report from the log's records.
#include "kiloservo/runtime/runtime.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "kiloservo/core/spsc_ring.hpp"
#include "kiloservo/io/config_schema.hpp"
#include "kiloservo/runtime/host_steal.hpp"

namespace kiloservo::runtime {
namespace {

using camera::FrameStatus;
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kNow = -std::numeric_limits<double>::infinity();  // send(): as soon as sent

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

// The run's own settings (the loop's are ServoLoop::create()'s).
Error validate(const RuntimeConfig& cfg) {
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
  return errors;
}

// The log: the loop pushes its records into a lock-free SPSC ring, wait-free (a full ring drops
// the record, counted: it never blocks the loop); a thread of its own drains the ring into the
// records, reserved for the run.
class Log {
 public:
  Log(std::size_t capacity, std::size_t expected_records) : ring_(capacity) {
    records_.reserve(expected_records);
    thread_ = std::thread([this] { drain(); });
  }
  Log(const Log&) = delete;
  Log& operator=(const Log&) = delete;
  ~Log() { finish(); }
  void push(const LogRecord& r) noexcept {
    if (!ring_.push(r)) ++dropped_;
  }
  // The records, the ring drained and the thread ended.
  std::vector<LogRecord>& finish() {
    if (thread_.joinable()) {
      done_.store(true, std::memory_order_release);
      thread_.join();
    }
    return records_;
  }
  [[nodiscard]] std::uint64_t dropped() const noexcept { return dropped_; }

 private:
  void drain() {
    LogRecord r;
    for (;;) {
      bool any = false;
      while (ring_.pop(r)) {
        records_.push_back(r);
        any = true;
      }
      if (!any) {
        if (done_.load(std::memory_order_acquire)) {
          while (ring_.pop(r)) records_.push_back(r);
          return;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
    }
  }
  SpscRing<LogRecord> ring_;
  std::vector<LogRecord> records_;
  std::uint64_t dropped_ = 0;  // the loop's
  std::atomic<bool> done_{false};
  std::thread thread_;
};

// Warm-up: a live stream's first frames come irregularly (sockets, buffers, the camera's own
// start). Servoing starts once `warmup_frames` frames in a row came within 1.5 periods each;
// the stage is at rest meanwhile, and each complete frame rehearses the detection (warm caches
// for the first servoed frames). A camera that sends nothing is given first_frame_timeout_s, one
// that streams settle_timeout_s; past that, or the stream ending, the error (the caller stops the
// source). An interrupt ends it too, without an error: `interrupted`.
std::optional<Error> settle(const RuntimeConfig& cfg, camera::FrameSource& source,
                            control::ServoLoop& servo, const std::atomic<bool>* interrupt,
                            const std::optional<CpuTimes>& cpu_at_start, bool& interrupted) {
  const double T = 1.0 / cfg.loop.scene.camera.fps;
  const double start = source.now_s();
  camera::Frame frame;
  std::uint64_t frames = 0;
  int steady = 0;
  double previous = -1.0;
  interrupted = false;
  while (steady < cfg.warmup_frames) {
    if (interrupt != nullptr && interrupt->load()) {
      interrupted = true;
      return std::nullopt;
    }
    const double left =
        start + (frames > 0 ? cfg.settle_timeout_s : cfg.first_frame_timeout_s) - source.now_s();
    if (left <= 0.0) break;
    const FrameStatus st = source.next(frame, std::min(left, 0.5));
    if (st == FrameStatus::kClosed) {
      return Error("camera: the stream ended during the warm-up, after " + std::to_string(frames) +
                   " frames");
    }
    if (st == FrameStatus::kTimeout) continue;
    ++frames;
    const bool regular = previous >= 0.0 && frame.arrival_s - previous < 1.5 * T &&
                         frame.missed_before == 0 && st == FrameStatus::kOk;
    steady = regular ? steady + 1 : 0;
    previous = frame.arrival_s;
    if (st == FrameStatus::kOk) servo.rehearse(frame.image);
    source.release();
  }
  if (steady >= cfg.warmup_frames) return std::nullopt;
  // On a virtual machine the likely cause may be the host's: say how much it took.
  const std::optional<double> steal = steal_pct(cpu_at_start, read_cpu_times());
  return Error("camera: the stream did not settle within " +
               io::format_number(frames > 0 ? cfg.settle_timeout_s : cfg.first_frame_timeout_s) +
               " s (" + std::to_string(cfg.warmup_frames) +
               " frames in a row within 1.5 frame periods each): is the camera streaming at " +
               io::format_number(cfg.loop.scene.camera.fps) + " fps?" +
               (steal && *steal >= 1.0
                    ? " (the hypervisor took " + io::format_number(std::round(*steal * 10) / 10) +
                          " % of the CPU time meanwhile)"
                    : ""));
}

// The loop from the first servoed frame on (runtime.hpp): turn() waits for the next frame and
// handles it, or the silence; false when the loop ends. Then finish(): the brake on the host clock
// if the camera is gone, the stop reason and the frame counts. Per turn nothing is allocated,
// locked (the log's ring and the stage's command ring are lock-free) or thrown.
class Loop {
 public:
  Loop(const RuntimeConfig& cfg, camera::FrameSource& source, sim::LiveStage* stage,
       const camera::TruthSource* truth, const std::atomic<bool>* interrupt,
       control::ServoLoop& servo, Log& log, RuntimeResult& res)
      : cfg_(cfg),
        source_(source),
        stage_(stage),
        truth_(truth),
        interrupt_(interrupt),
        servo_(servo),
        log_(log),
        res_(res),
        T_(1.0 / cfg.loop.scene.camera.fps),
        last_arrival_(source.now_s()) {}

  bool turn() noexcept;
  void finish();

 private:
  enum class End { kDuration, kCamera, kStamp, kRecording, kInterrupt, kFault };

  // The loop ends, for `why` unless it had a reason already.
  // The source's clock: every time of the loop's is on it (the frames' are).
  [[nodiscard]] double now() const noexcept { return source_.now_s(); }
  bool ended(End why) noexcept {
    if (end_ == End::kDuration) end_ = why;
    return false;
  }
  bool silence(double got, double deadline, double watchdog, bool skip_due) noexcept;
  bool arrived(FrameStatus status, double got) noexcept;
  void send(const control::ServoOutput& so, double earliest) noexcept;
  void log_frameless(double t, const control::ServoOutput& so) noexcept;
  // Until the forces are zero (five commands in a row; 20 s at most).
  void brake_on_host_clock(const char* fault);
  [[nodiscard]] std::string stop_reason(double silent_ms) const;

  const RuntimeConfig& cfg_;
  camera::FrameSource& source_;
  sim::LiveStage* stage_;
  const camera::TruthSource* truth_;
  const std::atomic<bool>* interrupt_;
  control::ServoLoop& servo_;
  Log& log_;
  RuntimeResult& res_;
  const double T_;

  camera::Frame frame_;
  End end_ = End::kDuration;
  bool have_first_ = false;
  double t0_ = 0.0;  // the first frame's exposure: the loop's t = 0
  double last_t_ = 0.0;
  double last_arrival_;
  std::uint64_t last_id_ = 0;
  double first_exposure_ = 0.0, last_exposure_ = 0.0;
  std::uint64_t id_span_ = 0;
  int rest_frames_ = 0;          // commands in a row with the forces at zero, while stopping
  bool stamp_jumped_ = false;    // a frame came stamped after its arrival (arrived())
  double stamp_ahead_ms_ = 0.0;  // by how much
  std::uint64_t stamp_id_ = 0;
  double next_tick_ = 0.0;    // while braking without frames: the next brake command
  double stall_from_ = -1.0;  // the arrival before a silence (negative: none)
  // The stage's drive takes each force from `earliest` or when it is sent, whichever is later,
  // and never before the force sent before it; the encoder predicts that force's motion from then.
  double last_apply_ = -std::numeric_limits<double>::infinity();
  double grace_until_ = -1.0;     // after the loop thread itself stalled: the camera's one period
  bool skipped_on_time_ = false;  // the last period handled was skipped on time (no frame yet)
  bool relock_failed_ = false;    // the frame that ended a stall could not be matched
  double relock_stall_ms_ = 0.0;
  bool late_ = false;  // the last frame was handed over late (a loop stall, counted once)
  double run_up_from_ = 0.0;
  std::uint64_t resumes_seen_ = 0;
};

// A brake's force ends where it stops the stage (ServoOutput::force_for_s).
void Loop::send(const control::ServoOutput& so, double earliest) noexcept {
  if (stage_ == nullptr) return;
  last_apply_ = std::max({now(), earliest, last_apply_});
  stage_->command(so.force_n, last_apply_, so.force_for_s);
  servo_.applied(last_apply_ - t0_);
}

// A command without a frame (a period skipped on time, a brake tick): no truth, no latency.
void Loop::log_frameless(double t, const control::ServoOutput& so) noexcept {
  LogRecord r;
  r.rec.t_s = t;
  r.rec.true_um = r.rec.velocity_um_s = r.rec.acceleration_um_s2 = {kNan, kNan};
  r.rec.measured_um = so.measured_um;
  r.rec.reference_um = so.servoed ? so.reference_um : so.measured_um;
  r.rec.force_n = so.force_n;
  r.rec.loop_us = kNan;
  r.rec.status = so.status;
  r.arrival_us = r.exposure_us = kNan;
  r.frame = false;
  log_.push(r);
}

bool Loop::turn() noexcept {
  if (interrupt_ != nullptr && interrupt_->load(std::memory_order_relaxed) && !servo_.stopping()) {
    servo_.stop("interrupted", last_t_);
    end_ = End::kInterrupt;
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
  const bool skip_due = have_first_ && stall_from_ < 0.0 && grace_until_ < 0.0 &&
                        !servo_.stopping() && !servo_.holding() && !servo_.skip_would_fault();
  const double skip_at = t0_ + last_t_ + T_ + servo_.sample_to_force_delay_s() + 0.2 * T_;
  const double watchdog = last_arrival_ + cfg_.watchdog_periods * T_;
  const double deadline = stall_from_ >= 0.0    ? next_tick_
                          : grace_until_ >= 0.0 ? grace_until_
                          : skip_due            ? std::min(skip_at, watchdog)
                                                : watchdog;
  const double timeout = have_first_ ? std::max(0.0, deadline - now()) : cfg_.first_frame_timeout_s;
  const FrameStatus status = source_.next(frame_, timeout);
  const double got = now();
  if (status == FrameStatus::kClosed && !source_.live() && have_first_) {
    return ended(End::kRecording);  // its last frame played
  }
  if (status == FrameStatus::kClosed || (status == FrameStatus::kTimeout && !have_first_)) {
    return ended(End::kCamera);
  }
  if (status == FrameStatus::kTimeout) return silence(got, deadline, watchdog, skip_due);
  return arrived(status, got);
}

// No frame by the deadline.
bool Loop::silence(double got, double deadline, double watchdog, bool skip_due) noexcept {
  // The wait itself overslept: the loop thread was not running (a host or hypervisor stall),
  // and a camera on the same host was stalled with it. It gets one period to send its next
  // frame before the brake: a brake is a stop and a run-up, and its commanded motion widens the
  // encoder's uncertainty for the re-acquisition.
  if (stall_from_ < 0.0 && grace_until_ < 0.0 && got - deadline > T_) {
    ++res_.loop_stalls;
    grace_until_ = got + T_;
    return true;
  }
  if (skip_due && got < watchdog) {
    const double ts = last_t_ + T_;
    servo_.skip(ts);
    const control::ServoOutput& so = servo_.output();
    send(so, t0_ + ts + servo_.sample_to_force_delay_s());
    ++res_.periods_skipped;
    skipped_on_time_ = true;
    log_frameless(ts, so);
    last_t_ = ts;
    return true;
  }
  // No frame for watchdog_periods (or one more period of a hold): brake now.
  if (stall_from_ < 0.0) {
    stall_from_ = last_arrival_;
    ++res_.camera_stalls;
  }
  if (got - last_arrival_ > cfg_.hold_s) return ended(End::kCamera);
  const double t = std::max(got - t0_, last_t_ + 1e-6);
  servo_.hold(t);
  const control::ServoOutput& so = servo_.output();
  send(so, kNow);  // the brake acts at once
  ++res_.hold_ticks;
  next_tick_ = got + T_;
  log_frameless(t, so);
  last_t_ = t;
  skipped_on_time_ = false;
  if (servo_.stopping()) {
    rest_frames_ = at_rest(so.force_n) ? rest_frames_ + 1 : 0;
    if (rest_frames_ >= 5) return false;
  }
  return true;
}

// A frame, complete or not.
bool Loop::arrived(FrameStatus status, double got) noexcept {
  const bool graced = grace_until_ >= 0.0;  // that stall is counted already
  grace_until_ = -1.0;
  // A frame handed over more than two periods after it arrived: the loop thread was stalled.
  const bool late_now = got - frame_.arrival_s > 2.0 * T_;
  if (late_now && !late_ && !graced) ++res_.loop_stalls;
  late_ = late_now;
  double stall_ms = 0.0;
  if (stall_from_ >= 0.0) {
    stall_ms = (frame_.arrival_s - stall_from_) * 1e3;
    res_.stall_ms_max = std::max(res_.stall_ms_max, stall_ms);
    stall_from_ = -1.0;
  }
  camera::ExposureTruth tr;
  const bool known = truth_ != nullptr && truth_->truth(frame_.frame_id, tr);
  const double exposure = known ? tr.exposure_s : frame_.exposure_s;
  // A frame cannot arrive before its exposure. One stamped more than a period after it came
  // has a time stamp that jumped (the camera's clock; the virtual camera's, Aravis' fake one,
  // counts and stamps its frames on the host's real-time clock), and neither its time nor its id
  // gap can be trusted: the run ends as for a camera gone, braked on the host clock. (Taken at
  // its word, a frame stamped 106 ms ahead, its id 108 ahead, was 107 frames lost, and the
  // stop's brake, dated from its time, held its first force for the 95 ms that followed.)
  if (exposure > frame_.arrival_s + T_) {
    stamp_jumped_ = true;
    stamp_ahead_ms_ = (exposure - frame_.arrival_s) * 1e3;
    stamp_id_ = frame_.frame_id;
    source_.release();
    return ended(End::kStamp);
  }
  const bool after_first = have_first_;
  if (!have_first_) {
    have_first_ = true;
    t0_ = exposure;
    first_exposure_ = exposure;
  } else {
    id_span_ += frame_.missed_before + 1;
  }
  // A camera that stalled may deliver a late frame and then none exposed meanwhile: the gap
  // between exposures, not only the silence before an arrival, is what the encoder bridges.
  const double exposure_gap_ms = after_first ? (exposure - last_exposure_) * 1e3 : 0.0;
  last_id_ = frame_.frame_id;
  last_exposure_ = exposure;
  last_arrival_ = frame_.arrival_s;
  const double t = exposure - t0_;
  if (after_first && skipped_on_time_ && t < last_t_ + 0.5 * T_) {  // its period was skipped
    ++res_.frames_too_late;
    res_.frames_missed += frame_.missed_before;
    if (status == FrameStatus::kOk) {
      servo_.measure(frame_.image, t);  // the encoder's measurement, not the controllers again
      ++res_.frames_complete;
    } else {
      ++res_.frames_incomplete;
    }
    source_.release();
    return true;
  }
  // Frames that never arrived: predicted across (ServoLoop counts them against its limit).
  const auto max_skip = static_cast<std::uint64_t>(cfg_.loop.max_skipped_frames) + 1;
  // (Not before the last command: a stall's brake commands already covered those periods.)
  for (std::uint64_t i = std::min(frame_.missed_before, max_skip); i >= 1; --i) {
    const double ti = t - static_cast<double>(i) * T_;
    if (ti > last_t_) servo_.skip(ti);
  }
  res_.frames_missed += frame_.missed_before;
  if (status == FrameStatus::kOk) {
    servo_.step(frame_.image, t, now() - t0_);  // a late frame's force acts from now
    ++res_.frames_complete;
  } else {
    servo_.skip(t);
    ++res_.frames_incomplete;
  }
  const control::ServoOutput& so = servo_.output();
  const double tc = now();
  // The drive latches the force at the design delay after the exposure (what the controller
  // and its feed-forward are tuned for), or when it comes if that is later (a frame handled
  // late).
  send(so, t0_ + t + servo_.sample_to_force_delay_s());
  source_.release();
  if (stall_ms > 0.0 && servo_.stopping() && servo_.first_fault() != nullptr &&
      end_ == End::kDuration && !relock_failed_) {
    relock_failed_ = true;  // the frame that ended a stall could not be matched unambiguously
    relock_stall_ms_ = std::max(stall_ms, exposure_gap_ms);
  }
  LogRecord r;
  r.rec.t_s = t;
  r.rec.true_um = known ? tr.stage_um : Vec2{kNan, kNan};
  r.rec.velocity_um_s = known ? tr.velocity_um_s : Vec2{kNan, kNan};
  r.rec.acceleration_um_s2 = {kNan, kNan};
  r.rec.measured_um = so.measured_um;
  r.rec.reference_um = so.servoed ? so.reference_um : so.measured_um;
  r.rec.force_n = so.force_n;
  r.rec.detect_us = so.detect_us;
  r.rec.loop_us = (tc - got) * 1e6;
  r.rec.status = so.status;
  r.arrival_us = (tc - frame_.arrival_s) * 1e6;
  r.exposure_us = (tc - exposure) * 1e6;
  r.stepped = status == FrameStatus::kOk;
  r.truth = known;
  r.servoed = so.servoed && !servo_.stopping();
  // The tracking figures leave out the run-up: skip_s after the start and after each resume.
  if (servo_.resumed() != resumes_seen_) {
    resumes_seen_ = servo_.resumed();
    run_up_from_ = t;
  }
  r.tracking = t >= run_up_from_ + cfg_.loop.skip_s;
  r.position_ok = so.position_ok;
  if (tc - exposure > T_) ++res_.deadline_misses;
  log_.push(r);
  last_t_ = t;
  skipped_on_time_ = false;
  if (servo_.stopping()) {
    if (end_ == End::kDuration && servo_.first_fault() != nullptr) end_ = End::kFault;
    rest_frames_ = at_rest(so.force_n) ? rest_frames_ + 1 : 0;
    return rest_frames_ < 5;
  }
  return t < cfg_.duration_s;
}

// No more frames (the camera is gone, or its time stamps jumped: from its last frame that could
// be trusted, and so too a stop under way when that frame came) but the stage may be moving: the
// controlled stop on the host clock, one command per frame period, until its forces are zero.
void Loop::brake_on_host_clock(const char* fault) {
  servo_.stop(fault, last_t_);
  send(servo_.output(), kNow);  // the brake acts at once
  double t = last_t_;
  for (int i = 0; i < 20000; ++i) {
    source_.sleep_until_s(now() + T_);
    t += T_;
    servo_.stop(fault, t);
    send(servo_.output(), kNow);
    rest_frames_ = at_rest(servo_.output().force_n) ? rest_frames_ + 1 : 0;
    if (rest_frames_ >= 5) break;
  }
}

void Loop::finish() {
  const double silent_ms = (now() - last_arrival_) * 1e3;
  if (end_ == End::kCamera || stamp_jumped_) {
    brake_on_host_clock(end_ == End::kCamera ? "camera-lost" : "time-stamp-jump");
  }
  res_.stop_reason = stop_reason(silent_ms);
  res_.stalls_resumed = servo_.resumed();
  res_.frames_expected = have_first_ ? id_span_ + 1 : 0;
  res_.frame_rate_fps = last_exposure_ > first_exposure_
                            ? static_cast<double>(id_span_) / (last_exposure_ - first_exposure_)
                            : 0.0;
}

// Empty when the duration ran out. `silent_ms`: since the last frame, when the loop ended.
std::string Loop::stop_reason(double silent_ms) const {
  // What the stop did: with no drive, nothing moved.
  const std::string stopped =
      stage_ != nullptr ? "the stage was stopped" : "the loop stopped (no drive)";
  const std::string braked = stage_ != nullptr ? "the stage was braked and stopped" : stopped;
  switch (end_) {
    case End::kDuration:
      return "";
    case End::kStamp: {
      char ahead[32];
      std::snprintf(ahead, sizeof ahead, "%.4g", stamp_ahead_ms_);
      return "camera: frame " + std::to_string(stamp_id_) + " was stamped " + ahead +
             " ms after it arrived: its clock jumped; " + braked;
    }
    case End::kCamera: {
      if (!have_first_) {
        return "camera: no first frame within " + std::to_string(cfg_.first_frame_timeout_s) + " s";
      }
      char wd[32];
      std::snprintf(wd, sizeof wd, "%.3g", cfg_.watchdog_periods);
      return "camera: no frame for " + std::to_string(silent_ms).substr(0, 5) + " ms after frame " +
             std::to_string(last_id_) + ": it disappeared (silent beyond the " +
             std::to_string(static_cast<int>(std::lround(cfg_.hold_s * 1e3))) + " ms hold); " +
             (stage_ != nullptr
                  ? "the stage was braked from " + std::string(wd) + " frame periods on and stopped"
                  : stopped);
    }
    case End::kRecording:
      return "the recording ended: its " + std::to_string(id_span_ + 1) + " frames played";
    case End::kInterrupt:
      return "interrupted: " + stopped;
    case End::kFault:
      if (relock_failed_) {
        return "camera: stalled " + std::to_string(relock_stall_ms_).substr(0, 5) +
               " ms; the position could not be re-acquired after it (" + servo_.first_fault() +
               " at t = " + std::to_string(servo_.first_fault_t_s()) + " s): " + braked;
      }
      return std::string("fault: ") + servo_.first_fault() +
             " at t = " + std::to_string(servo_.first_fault_t_s()) + " s: " + stopped;
  }
  return "";
}

// The figures of the run from its log.
void report(const std::vector<LogRecord>& records, const RuntimeConfig& cfg,
            const control::ServoLoop& servo, RuntimeResult& res) {
  const bool cv_mode = cfg.loop.mode == control::LoopMode::kConstantVelocity;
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
  out.faults = servo.faults();
  if (servo.first_fault() != nullptr) {
    out.first_fault = std::string(servo.first_fault()) +
                      " at t = " + std::to_string(servo.first_fault_t_s()) + " s";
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
}

}  // namespace

Expected<RuntimeResult> run_runtime(const RuntimeConfig& cfg, camera::FrameSource& source,
                                    sim::LiveStage* stage, const camera::TruthSource* truth,
                                    const std::atomic<bool>* interrupt) {
  Error errors = validate(cfg);
  control::ClosedLoopConfig loop_config = cfg.loop;
  loop_config.forces_act = stage != nullptr;  // no drive: the forces are logged, not applied
  auto servo = control::ServoLoop::create(loop_config);
  if (!servo) errors.merge(servo.error());
  if (!errors.empty()) return errors;
  const double T = 1.0 / cfg.loop.scene.camera.fps;

  RuntimeResult res;
  Log log(cfg.log_capacity, static_cast<std::size_t>(cfg.duration_s / T * 1.05) + 4096);
  res.realtime = apply_realtime(cfg.realtime);
  if (stage != nullptr) stage->reset(source.now_s());
  const std::optional<CpuTimes> cpu_at_start = read_cpu_times();
  if (auto s = source.start(); !s) return s.error();
  if (source.live()) {
    bool interrupted = false;
    if (std::optional<Error> e =
            settle(cfg, source, *servo, interrupt, cpu_at_start, interrupted)) {
      source.stop();
      return *e;
    }
    if (interrupted) {
      source.stop();
      res.stop_reason = "interrupted during the warm-up, before servoing: the stage did not move";
      res.host_steal_pct = steal_pct(cpu_at_start, read_cpu_times());
      return res;
    }
  }
  const auto wall0 = std::chrono::steady_clock::now();
  // The detections of the servoed frames: the warm-up's rehearsals ran the detector too.
  const detect::TrackingWorkspace& detections = servo->frame_encoder().tracking();
  const std::uint64_t tracked_before = detections.tracked_frames();
  const std::uint64_t full_before = detections.full_detections();
  Loop loop(cfg, source, stage, truth, interrupt, *servo, log, res);
  while (loop.turn()) {
  }
  loop.finish();
  source.stop();
  res.host_steal_pct = steal_pct(cpu_at_start, read_cpu_times());
  const std::vector<LogRecord>& records = log.finish();
  res.log_dropped = log.dropped();
  report(records, cfg, *servo, res);
  res.loop.tracked_frames = detections.tracked_frames() - tracked_before;
  res.loop.full_detections = detections.full_detections() - full_before;
  res.loop.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return res;
}

}  // namespace kiloservo::runtime
