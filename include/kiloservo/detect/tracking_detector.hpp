// SPDX-License-Identifier: MIT
// TrackingDetector: feature centres from windows around the predicted edges, with a full-frame
// detection (feature_detector.hpp) whenever tracking cannot be trusted.
//
// After a full detection each feature becomes a track: its four edge lines, edge-fit's own (the
// detector's edge_lines(); another method's features are refitted by the same area edge estimator,
// subpixel_edge.hpp, edge_fit.hpp). On the next frame the lines
// move by the predicted image shift (the encoder's prediction), and only the pixels of the edge
// windows around them are read: one dense pass of edge points, robust lines, the centre from the
// corners — no histogram, no labelling, no coarse search. A second pass re-centres the windows
// when the measured shift differs from the prediction by more than `recentre_px`.
//
// Checks, each of which makes the frame fall back to a full detection (and re-seeds the tracks):
// an edge fit fails, a centre lands farther than `max_shift_error_px` from its prediction, the
// width or height changes by more than `max_size_change_px`, or the edge residual exceeds
// `max_quality_px`. A feature entering the view — a lattice site next to a track (one lattice
// vector away, or beyond up to three sites known to be empty; where that site lies beyond the
// border, the sites a lattice vector across from it or from the next one along; the tracks
// including those entered this frame) comes inside the image by `enter_margin_px` (its turned
// box) with no track and not known to be empty (a missing feature seen by the last full
// detection, recorded only 2 px farther inside, so that a feature the detector had left out as
// incomplete is not mistaken for one) — is sought first
// where the track's lines moved onto the site predict it: refitted as a track, with a track's
// checks, and 1 px clear of the image border. Failing that it is detected in a view around its
// site with the last full detection's grey levels (detect_part()). Either way it joins the
// tracks; only when the view holds no feature though the site is 2 px inside (a missing
// feature: the full detection records it) does the frame fall back. A track whose box comes within
// `border_margin_px` of the border (its box turned as the feature is) leaves quietly. Near the
// border the feature set can thus differ from a full detection's for a frame or two as a feature
// enters or leaves.
//
// Real-time contract: the workspace allocates everything at construction; track() is noexcept and
// allocates nothing.
#pragma once

#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "kiloservo/core/image.hpp"
#include "kiloservo/core/vec2.hpp"
#include "kiloservo/detect/edge_fit.hpp"
#include "kiloservo/detect/feature_detector.hpp"

namespace kiloservo::detect {

struct TrackingConfig {
  DetectorConfig detector;  // the full detection; its edge_window_px and corner_margin_px too
  Vec2 lattice_x_px{240.0 / 3.08, 0.0};  // the pattern's lattice vectors in the image
  Vec2 lattice_y_px{0.0, 115.0 / 3.08};
  double max_shift_error_px = 1.5;
  double recentre_px = 0.3;
  double max_size_change_px = 0.5;
  double max_quality_px = 0.3;
  double border_margin_px = 0.5;
  double enter_margin_px = 0.5;
};

Error validate(const TrackingConfig& config);

enum class TrackStatus : std::uint8_t {
  tracked,         // every feature from its windows
  full_detection,  // a full-frame detection this frame (first frame, a check failed, entering)
  detect_failed,   // the full detection's status was not ok (see detect_status())
};

const char* to_string(TrackStatus status) noexcept;

// Why the last full detection happened.
enum class FallbackReason : std::uint8_t {
  none,
  no_tracks,
  fit_failed,
  shift_error,
  size_change,
  quality,
  feature_entering,
};

class TrackingWorkspace {
 public:
  TrackingWorkspace(const TrackingConfig& config, int max_width, int max_height);

  [[nodiscard]] std::span<const Feature> features() const noexcept {
    return {features_.data(), feature_count_};
  }
  [[nodiscard]] DetectStatus detect_status() const noexcept { return detect_status_; }
  [[nodiscard]] FallbackReason fallback_reason() const noexcept { return reason_; }
  [[nodiscard]] std::uint64_t full_detections() const noexcept { return full_detections_; }
  [[nodiscard]] std::uint64_t tracked_frames() const noexcept { return tracked_frames_; }
  // Features that entered and were detected in a view around their site (no full detection).
  [[nodiscard]] std::uint64_t entered_features() const noexcept { return entered_features_; }
  // The next frame makes a full detection.
  void reset() noexcept { track_count_ = 0; }

  struct Track {
    EdgeLine lines[4];  // top, bottom, left, right
    double width_px = 0.0;
    double height_px = 0.0;
    Vec2 centre_px;
    Vec2 half_extent_px;  // half its turned box's width and height (TrackingAccess::half_extent)
    // What lies beyond each edge's substrate level region (edge_pass.hpp's Neighbour, 0 not
    // measured yet): measured by the first refit, kept by the next.
    std::uint8_t neighbour[4] = {};
    // The blur of its edges in px (pixel_locking.hpp; NaN not measured yet): likewise; from the
    // full detection's where that measured it.
    double blur_px = std::numeric_limits<double>::quiet_NaN();
    double window_px = 0.0;  // the edge window its neighbours were measured with (0: none yet)
  };

 private:
  friend TrackStatus track(ConstGrayView image, Vec2 predicted_shift_px,
                           const TrackingConfig& config, TrackingWorkspace& workspace) noexcept;
  friend struct TrackingAccess;
  DetectorWorkspace full_;
  DetectorWorkspace enter_;  // detection in the view around an entering feature's site
  std::vector<Track> tracks_;
  std::size_t track_count_ = 0;
  std::vector<Track> next_;  // this frame's refits, committed when every check passes
  std::vector<Vec2> empty_sites_;
  std::size_t empty_count_ = 0;
  // Track centres bucketed on a grid of cells as wide as the neighbour tolerance: whether a
  // lattice site has a track reads the cells around it, not every track (linear in the tracks).
  std::vector<std::int32_t> cell_head_;  // per cell: the first track in it (-1: none)
  std::vector<std::int32_t> cell_next_;  // per track: the next one in its cell
  double per_cell_ = 1.0;                // cells per px
  int grid_width_ = 0, grid_height_ = 0;
  bool grid_on_ = false;  // the tracks are in it (more than a few)
  std::vector<Feature> features_;
  std::size_t feature_count_ = 0;
  // Per-edge scratch.
  std::vector<double> s_, t_, half_, sums_, outside_, scratch_;
  std::vector<std::uint8_t> inlier_;
  std::vector<std::int32_t> grey_;
  std::vector<float> d_, residual_f_;
  DetectStatus detect_status_ = DetectStatus::ok;
  FallbackReason reason_ = FallbackReason::none;
  std::uint64_t full_detections_ = 0;
  std::uint64_t tracked_frames_ = 0;
  std::uint64_t entered_features_ = 0;
};

// `predicted_shift_px`: how far the features move in the image since the last call.
TrackStatus track(ConstGrayView image, Vec2 predicted_shift_px, const TrackingConfig& config,
                  TrackingWorkspace& workspace) noexcept;

}  // namespace kiloservo::detect
