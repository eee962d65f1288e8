// SPDX-License-Identifier: MIT
// The summary.json keys that `simulate` and `run` share: the closed loop's figures
// (control::ClosedLoopResult), null where a figure was not measured.
#pragma once

#include <nlohmann/json.hpp>

#include "kiloservo/control/closed_loop.hpp"

namespace kiloservo::apps {

// frames, frames_lost, detect_us_p50/p99, loop_latency_us_p50/p99/max, encoder_error_um_rms,
// tracking_error_um_rms/max, feature_velocity_error_pct_max, settle_ms_p50, faults, first_fault.
nlohmann::json loop_summary_json(const control::ClosedLoopResult& r);

}  // namespace kiloservo::apps
