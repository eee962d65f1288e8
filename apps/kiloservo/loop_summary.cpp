// SPDX-License-Identifier: MIT
#include "loop_summary.hpp"

namespace kiloservo::apps {
namespace {

nlohmann::json figure(const std::optional<double>& v) {
  return v ? nlohmann::json(*v) : nlohmann::json(nullptr);
}

}  // namespace

nlohmann::json loop_summary_json(const control::ClosedLoopResult& r) {
  nlohmann::json j;
  j["frames"] = r.frames.size();
  j["frames_lost"] = r.frames_lost;
  j["tracked_frames"] = r.tracked_frames;
  j["full_detections"] = r.full_detections;
  j["detect_us_p50"] = r.detect_us_p50;
  j["detect_us_p99"] = r.detect_us_p99;
  j["loop_latency_us_p50"] = r.loop_latency_us_p50;
  j["loop_latency_us_p99"] = r.loop_latency_us_p99;
  j["loop_latency_us_max"] = r.loop_latency_us_max;
  j["encoder_error_um_rms"] = figure(r.encoder_error_um_rms);
  j["tracking_error_um_rms"] = figure(r.tracking_error_um_rms);
  j["tracking_error_um_max"] = figure(r.tracking_error_um_max);
  j["feature_velocity_error_pct_max"] = figure(r.feature_velocity_error_pct_max);
  j["settle_ms_p50"] = figure(r.settle_ms_p50);
  j["faults"] = r.faults;
  j["first_fault"] =
      r.first_fault.empty() ? nlohmann::json(nullptr) : nlohmann::json(r.first_fault);
  return j;
}

}  // namespace kiloservo::apps
