// SPDX-License-Identifier: MIT
// ClosedLoop: the whole paper in simulation — frames rendered from the simulated stage's own
// motion go through detection, the visual encoder, the reference (stop-and-go or constant
// velocity) and the axis controllers, and the controllers' forces move the stage.
//
// One frame k, time stamp t_k = k·T (mid-exposure):
//   1. the camera simulator renders the stage's state at t_k (position, and its velocity over the
//      exposure: motion blur);
//   2. the frame encoder (tracking detection + visual encoder) measures the position;
//   3. the reference and the PID + feed-forward compute the forces;
//   4. the stage runs on the previous forces for the sample-to-force delay (half the exposure +
//      read-out + compute, from [control]), then on the new ones up to t_{k+1} (zero-order hold).
// The simulated computation delay is the configured one, not the host's: the run is
// deterministic for a seed (the sensor, product and stage seeds), whatever the machine.
//
// Safety: a detection fault, an encoder fault (any status but ok; too_few_features for more than
// three frames in a row), a lost target or row, a re-plan beyond its features, or a non-finite
// value anywhere ends servoing: a controlled stop — the forces brake the last measured velocity
// at stop_decel_m_s2 through the nominal model, open loop (the measurement is not trusted any
// more), then go to zero. Each such event counts in `faults`; the stage is not restarted.
//
// Set-up allocates the log for the whole duration; the per-frame calls of the loop (render,
// encoder, references, controllers, plant) allocate nothing — only the stop-and-go step records
// of the report grow. This is a library function: `kiloservo simulate` only formats its result.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "kiloservo/control/control_config.hpp"
#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/vec2.hpp"
#include "kiloservo/sim/scene_config.hpp"
#include "kiloservo/sim/stage_config.hpp"

namespace kiloservo::control {

enum class LoopMode : std::uint8_t { kStopAndGo, kConstantVelocity };

struct ClosedLoopConfig {
  sim::SceneConfig scene;
  sim::StageConfig stage;
  ControlConfig control;
  LoopMode mode = LoopMode::kConstantVelocity;
  double velocity_um_s = 20000.0;  // constant velocity along stage x
  double duration_s = 3.0;
  double settle_band_um = 0.5;  // stop-and-go settling figure: within ±this of the target
  double skip_s = 0.1;          // constant velocity: figures after this (the run-up)
  double blind_from_s = -1.0;   // fault injection: frames from this time on are black (if >= 0)
};

// One line of log.csv.
struct FrameRecord {
  double t_s = 0.0;
  Vec2 true_um, measured_um, reference_um;
  Vec2 velocity_um_s;       // true
  Vec2 acceleration_um_s2;  // true
  Vec2 force_n;             // commanded this frame
  double detect_us = 0.0;   // host time of detection + encoder
  double loop_us = 0.0;     // host time of the whole frame's computation (detect → force)
  const char* status = "ok";
};

struct FeatureCrossing {
  double t_s = 0.0;
  double velocity_um_s = 0.0;  // true stage velocity along x when the camera centre crossed it
};

struct StepRecord {
  double start_s = 0.0;
  double settle_ms = 0.0;        // last time outside the band, from the start (NaN: never inside)
  std::vector<double> t_ms;      // since the start
  std::vector<double> error_um;  // |true − target|
};

struct ClosedLoopResult {
  std::vector<FrameRecord> frames;
  std::vector<FeatureCrossing> crossings;
  std::vector<StepRecord> steps;
  std::uint64_t frames_lost = 0;  // frames without an ok position
  std::uint64_t faults = 0;
  std::string first_fault;  // empty: none
  // Figures (null where they do not apply to the mode).
  std::optional<double> encoder_error_um_rms, tracking_error_um_rms, tracking_error_um_max,
      feature_velocity_error_pct_max, settle_ms_p50;
  double detect_us_p50 = 0, detect_us_p99 = 0, loop_latency_us_p50 = 0, loop_latency_us_p99 = 0,
         loop_latency_us_max = 0;
  double wall_s = 0.0;  // host time of the run
};

// `progress(simulated_s)` is called about once per simulated second (may be empty).
Expected<ClosedLoopResult> run_closed_loop(const ClosedLoopConfig& config,
                                           const std::function<void(double)>& progress = {});

}  // namespace kiloservo::control
