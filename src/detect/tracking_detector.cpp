// SPDX-License-Identifier: MIT
#include "kiloservo/detect/tracking_detector.hpp"
#include "kiloservo/io/config_schema.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "edge_pass.hpp"
#include "kiloservo/detect/edge_window.hpp"

namespace kiloservo::detect {
namespace {

using pass::corners_of;
using pass::kAlongX;
using pass::kBottom;
using pass::kLeft;
using pass::kRight;
using pass::kTop;

}  // namespace

const char* to_string(TrackStatus status) noexcept {
  switch (status) {
    case TrackStatus::tracked:
      return "tracked";
    case TrackStatus::full_detection:
      return "full_detection";
    case TrackStatus::detect_failed:
      return "detect_failed";
  }
  return "unknown";
}

Error validate(const TrackingConfig& c) {
  Error errors = validate(c.detector);
  const auto check = [&errors](const char* name, double value, double lo, double hi) {
    io::check_bounds(errors, std::string("tracking: ") + name, value, io::Bounds{lo, hi});
  };
  check("max_shift_error_px", c.max_shift_error_px, 0.01, 100);
  check("recentre_px", c.recentre_px, 0, 100);
  check("max_size_change_px", c.max_size_change_px, 0.01, 100);
  check("max_quality_px", c.max_quality_px, 0.01, 100);
  check("border_margin_px", c.border_margin_px, 0, 100);
  check("enter_margin_px", c.enter_margin_px, 0, 100);
  if (!(norm(c.lattice_x_px) >= 4 && norm(c.lattice_y_px) >= 4 &&
        std::abs(cross(c.lattice_x_px, c.lattice_y_px)) >=
            0.5 * norm(c.lattice_x_px) * norm(c.lattice_y_px))) {
    errors.add("tracking: lattice vectors must be at least 4 px long and at least 30 deg apart");
  }
  return errors;
}

namespace {

// The margin around an entering feature's predicted box that its view adds: the edge windows,
// their level pixels and the coarse search's start beyond the box, and the prediction's error.
// `window_px`: the edge window of the feature's blur (edge_window.hpp).
int enter_pad_px(double window_px) noexcept { return static_cast<int>(std::ceil(window_px)) + 6; }

// A lattice site and a track centre within this distance are the same site.
double neighbour_tolerance_px(const TrackingConfig& config) noexcept {
  return 0.3 * std::min(norm(config.lattice_x_px), norm(config.lattice_y_px));
}

// The largest view around an entering site: a feature no larger than the lattice cell, padded.
int enter_view_px(const TrackingConfig& config, int max_px) noexcept {
  const double cell = norm(config.lattice_x_px) + norm(config.lattice_y_px);
  const double view =
      std::min(cell, 1e6) + 2.0 * enter_pad_px(config.detector.max_edge_window_px) + 2.0;
  return std::clamp(static_cast<int>(std::ceil(view)), 0, std::max(max_px, 0));
}

}  // namespace

TrackingWorkspace::TrackingWorkspace(const TrackingConfig& config, int max_width, int max_height)
    : full_(config.detector, max_width, max_height),
      enter_(config.detector, enter_view_px(config, max_width), enter_view_px(config, max_height)),
      tracks_(static_cast<std::size_t>(std::max(config.detector.max_features, 1))),
      next_(tracks_.size()),
      empty_sites_(4 * tracks_.size()),
      features_(tracks_.size()) {
  const auto n = static_cast<std::size_t>(std::max(max_width, max_height) + 1);
  for (auto* v : {&s_, &t_, &half_, &sums_, &outside_}) v->resize(4 * n);
  scratch_.resize(n);
  inlier_.resize(n);
  grey_.resize(13 * n);
  d_.resize(4 * n);
  residual_f_.resize(n);
  const double cell_px = std::max(neighbour_tolerance_px(config), 1.0);
  per_cell_ = 1.0 / cell_px;
  grid_width_ = static_cast<int>(std::max(max_width, 1) * per_cell_) + 2;
  grid_height_ = static_cast<int>(std::max(max_height, 1) * per_cell_) + 2;
  cell_head_.assign(static_cast<std::size_t>(grid_width_) * static_cast<std::size_t>(grid_height_),
                    -1);
  cell_next_.resize(next_.size());
}

struct TrackingAccess {
  using Track = TrackingWorkspace::Track;

  // One pass of area edge points along the straight part of each edge, every `step` px, and
  // robust lines through them (edge_pass.hpp): `lines` in, refitted lines out, with the window
  // of the track's blur (run_with_blur_window(), as full detection).
  static bool refit(ConstGrayView image, const TrackingConfig& config, TrackingWorkspace& ws,
                    Track& track, int step) noexcept {
    return run_with_blur_window(ws.full_.edge_windows(), track.blur_px,
                                [&](const PixelLocking& window) {
                                  return refit_with(image, config, ws, track, step, window);
                                });
  }

  static bool refit_with(ConstGrayView image, const TrackingConfig& config, TrackingWorkspace& ws,
                         Track& track, int step, const PixelLocking& window) noexcept {
    const pass::Scratch scratch{ws.s_.data(),       ws.t_.data(),         ws.half_.data(),
                                ws.sums_.data(),    ws.outside_.data(),   ws.grey_.data(),
                                ws.scratch_.data(), ws.inlier_.data(),    ws.s_.size() / 4,
                                ws.d_.data(),       ws.residual_f_.data()};
    pass::EdgePass edge_pass(image, window.window_px(), config.detector.corner_margin_px, scratch,
                             &window);
    // The neighbours beyond the edges were measured for the level regions of a window: with
    // another, anew.
    if (track.window_px != window.window_px()) {
      std::fill(std::begin(track.neighbour), std::end(track.neighbour), std::uint8_t{0});
      track.window_px = window.window_px();
    }
    std::array<int, 4> first{}, count{};
    pass::Crowding crowding;
    for (std::size_t e = 0; e < 4; ++e) {
      const auto n = static_cast<pass::Neighbour>(track.neighbour[e]);
      crowding.edge[e] =
          n == pass::Neighbour::unknown && step == 1 ? pass::Neighbour::unmeasured : n;
    }
    pass::Blur blur{track.blur_px};
    const bool ok = edge_pass.run(track.lines, step, nullptr, first, count, crowding, blur,
                                  /*keep_points=*/false);
    track.blur_px = blur.sigma_px;
    for (std::size_t e = 0; e < 4; ++e) {
      track.neighbour[e] = static_cast<std::uint8_t>(crowding.edge[e]);
    }
    return ok;
  }

  // A feature's edge lines moved by `by` in the image.
  static void move(EdgeLine* lines, Vec2 by) noexcept {
    for (int e = 0; e < 4; ++e) {
      lines[e].c0 += kAlongX[e] ? by.y : by.x;
      lines[e].s_ref += kAlongX[e] ? by.x : by.y;
    }
  }

  static Feature feature_of(const Track& track) noexcept {
    const EdgeLine* lines = track.lines;
    const auto c = corners_of(lines);
    Feature f;
    f.blur_px = track.blur_px;
    f.centre_px = 0.25 * (c[0] + c[1] + c[2] + c[3]);
    f.width_px = 0.5 * (pass::length(c[1] - c[0]) + pass::length(c[3] - c[2]));
    f.height_px = 0.5 * (pass::length(c[2] - c[0]) + pass::length(c[3] - c[1]));
    const double angle = 0.25 * (std::atan(lines[kTop].c1) + std::atan(lines[kBottom].c1) -
                                 std::atan(lines[kLeft].c1) - std::atan(lines[kRight].c1));
    f.orientation_deg = angle * 180.0 / std::numbers::pi;
    double sum_sq = 0.0;
    for (int e = 0; e < 4; ++e) sum_sq += lines[e].rms_px * lines[e].rms_px;
    f.quality_px = std::sqrt(0.25 * sum_sq);
    const double x0 = std::min(c[0].x, c[2].x), x1 = std::max(c[1].x, c[3].x);
    const double y0 = std::min(c[0].y, c[1].y), y1 = std::max(c[2].y, c[3].y);
    f.box = {static_cast<int>(std::lround(x0)), static_cast<int>(std::lround(y0)),
             static_cast<int>(std::lround(x1 - x0)), static_cast<int>(std::lround(y1 - y0))};
    return f;
  }

  // Lines from a detected feature's centre, size and orientation.
  static void seed_lines(const Feature& f, EdgeLine* lines) noexcept {
    const double slope = std::tan(f.orientation_deg * std::numbers::pi / 180.0);
    const Vec2 c = f.centre_px;
    lines[kTop] = {c.y - 0.5 * f.height_px, slope, c.x, 0.0, 2, 2};
    lines[kBottom] = {c.y + 0.5 * f.height_px, slope, c.x, 0.0, 2, 2};
    lines[kLeft] = {c.x - 0.5 * f.width_px, -slope, c.y, 0.0, 2, 2};
    lines[kRight] = {c.x + 0.5 * f.width_px, -slope, c.y, 0.0, 2, 2};
  }

  // Half the x and y extents of a feature w × h px whose top edge has slope `slope`: a turned
  // one reaches beyond w/2 and h/2 (at 12°, a 72 × 26 px rectangle 20 px above and below its
  // centre, not 13: tracks were kept with a corner 7 px beyond the border).
  static Vec2 half_extent(double w, double h, double slope) noexcept {
    const double c = 1.0 / std::sqrt(1.0 + slope * slope);
    const double s = std::abs(slope) * c;
    return {0.5 * (w * c + h * s), 0.5 * (w * s + h * c)};
  }
  static Vec2 half_extent(const Feature& f, const EdgeLine& top) noexcept {
    return half_extent(f.width_px, f.height_px, top.c1);
  }
  static Vec2 half_extent(const Track& t) noexcept { return t.half_extent_px; }

  static bool inside(ConstGrayView image, Vec2 centre, Vec2 half, double margin) noexcept {
    return centre.x - half.x - margin >= -0.5 &&
           centre.x + half.x + margin <= image.width() - 0.5 &&
           centre.y - half.y - margin >= -0.5 && centre.y + half.y + margin <= image.height() - 0.5;
  }

  // The grid of track centres (TrackingWorkspace::cell_head_), for more than kLinearUpTo tracks
  // (fewer are simply scanned): tracks[0..n) go in with grid_begin(), later ones with grid_add(),
  // near_track() looks them up, and grid_end() takes them out (only their cells are touched).
  static constexpr std::size_t kLinearUpTo = 32;
  static std::size_t cell_of(const TrackingWorkspace& ws, Vec2 p) noexcept {
    const auto clamp_cell = [&](double v, int n) {
      return static_cast<std::size_t>(
          std::clamp(static_cast<int>(std::floor((v + 0.5) * ws.per_cell_)), 0, n - 1));
    };
    return clamp_cell(p.y, ws.grid_height_) * static_cast<std::size_t>(ws.grid_width_) +
           clamp_cell(p.x, ws.grid_width_);
  }
  static void grid_add(TrackingWorkspace& ws, const Track* tracks, std::size_t i) noexcept {
    if (!ws.grid_on_) return;
    const std::size_t cell = cell_of(ws, tracks[i].centre_px);
    ws.cell_next_[i] = ws.cell_head_[cell];
    ws.cell_head_[cell] = static_cast<std::int32_t>(i);
  }
  static void grid_begin(TrackingWorkspace& ws, const Track* tracks, std::size_t n) noexcept {
    ws.grid_on_ = n > kLinearUpTo;
    for (std::size_t i = 0; i < n && ws.grid_on_; ++i) grid_add(ws, tracks, i);
  }
  static void grid_end(TrackingWorkspace& ws, const Track* tracks, std::size_t n) noexcept {
    for (std::size_t i = 0; i < n && ws.grid_on_; ++i) {
      ws.cell_head_[cell_of(ws, tracks[i].centre_px)] = -1;
    }
    ws.grid_on_ = false;
  }
  // Whether one of tracks[0..n) lies within `tolerance` of p (squared distances: no square root
  // per pair).
  static bool near_track(const TrackingWorkspace& ws, const Track* tracks, std::size_t n, Vec2 p,
                         double tolerance) noexcept {
    const double limit = tolerance * tolerance;
    const auto near = [&](std::size_t i) {
      const Vec2 d = tracks[i].centre_px - p;
      return dot(d, d) < limit;
    };
    if (!ws.grid_on_) {
      for (std::size_t i = 0; i < n; ++i) {
        if (near(i)) return true;
      }
      return false;
    }
    const int reach = static_cast<int>(std::ceil(tolerance * ws.per_cell_));
    const auto cx = static_cast<int>(std::floor((p.x + 0.5) * ws.per_cell_));
    const auto cy = static_cast<int>(std::floor((p.y + 0.5) * ws.per_cell_));
    for (int y = std::max(cy - reach, 0); y <= std::min(cy + reach, ws.grid_height_ - 1); ++y) {
      for (int x = std::max(cx - reach, 0); x <= std::min(cx + reach, ws.grid_width_ - 1); ++x) {
        const auto cell = static_cast<std::size_t>(y * ws.grid_width_ + x);
        for (std::int32_t i = ws.cell_head_[cell]; i >= 0;
             i = ws.cell_next_[static_cast<std::size_t>(i)]) {
          if (near(static_cast<std::size_t>(i))) return true;
        }
      }
    }
    return false;
  }
  static bool near_any(std::span<const Vec2> points, Vec2 p, double tolerance) noexcept {
    const double limit = tolerance * tolerance;
    for (const Vec2& q : points) {
      const Vec2 d = q - p;
      if (dot(d, d) < limit) return true;
    }
    return false;
  }

  enum class Entry { added, not_yet, full };

  // Feature `f` (its lines in `t`) as the track at next_[count], and this frame's feature there.
  static void keep(Track t, const Feature& f, TrackingWorkspace& ws, std::size_t& count) noexcept {
    t.centre_px = f.centre_px;
    t.width_px = f.width_px;
    t.height_px = f.height_px;
    t.half_extent_px = half_extent(f, t.lines[kTop]);
    ws.next_[count] = t;
    ws.features_[count] = f;
    ++count;
  }

  // An entering feature kept (keep()) and counted.
  static Entry join(const Track& t, const Feature& f, TrackingWorkspace& ws,
                    std::size_t& count) noexcept {
    keep(t, f, ws, count);
    ++ws.entered_features_;
    return Entry::added;
  }

  // Track `t`, its lines moved to where the feature is predicted (centre `predicted`), refitted
  // into `f` — again from its own lines when the centre moved by more than `recentre_px` — and
  // checked against the track `like` it was predicted from: none, or why it fails.
  static FallbackReason refit_checked(ConstGrayView image, Vec2 predicted, const Track& like,
                                      const TrackingConfig& config, TrackingWorkspace& ws, Track& t,
                                      Feature& f) noexcept {
    const auto off_by_more = [&predicted](const Feature& g, double limit) {
      const Vec2 d = g.centre_px - predicted;
      return dot(d, d) > limit * limit;
    };
    if (!refit(image, config, ws, t, 1)) return FallbackReason::fit_failed;
    f = feature_of(t);
    if (off_by_more(f, config.recentre_px)) {
      if (!refit(image, config, ws, t, 1)) return FallbackReason::fit_failed;
      f = feature_of(t);
    }
    if (off_by_more(f, config.max_shift_error_px)) return FallbackReason::shift_error;
    if (std::abs(f.width_px - like.width_px) > config.max_size_change_px ||
        std::abs(f.height_px - like.height_px) > config.max_size_change_px) {
      return FallbackReason::size_change;
    }
    if (f.quality_px > config.max_quality_px) return FallbackReason::quality;
    return FallbackReason::none;
  }

  // The track `like` moved onto `site` (the pattern is rigid: the feature there has its shape)
  // and refitted as a track is, with a track's checks (refit_checked()); false if it fails any
  // (a missing feature, a defect: the view decides).
  static bool enter_predicted(ConstGrayView image, Vec2 site, const Track& like,
                              const TrackingConfig& config, TrackingWorkspace& ws, Track& t,
                              Feature& f) noexcept {
    t = like;
    move(t.lines, site - like.centre_px);
    std::fill(std::begin(t.neighbour), std::end(t.neighbour), std::uint8_t{0});
    return refit_checked(image, site, like, config, ws, t, f) == FallbackReason::none;
  }

  // A feature entering at `site`, the size of its neighbour `like`, appended as a track at
  // next_[count] (the rest stay tracked). Its neighbour's lines moved onto the site are
  // refitted (enter_predicted()); the feature joins if it passes and lies a pixel inside the
  // image, clear of the border as the blob a full detection reports is. Else it is detected in
  // a view around the site. Not found there: not yet complete while the site is within 2 px of
  // the border; farther inside, a full detection decides (it records missing features as empty
  // sites).
  static Entry enter(ConstGrayView image, Vec2 site, const Track& like,
                     const TrackingConfig& config, TrackingWorkspace& ws, std::size_t& count,
                     double tolerance) noexcept {
    if (count >= ws.next_.size()) return Entry::full;
    {
      Track t;
      Feature f;
      if (enter_predicted(image, site, like, config, ws, t, f) &&
          inside(image, f.centre_px, half_extent(f, t.lines[kTop]), 1.0)) {
        return join(t, f, ws, count);
      }
    }
    const double pad = enter_pad_px(ws.full_.edge_windows().for_blur(like.blur_px).window_px());
    const Vec2 reach = half_extent(like);
    const double hx = reach.x + pad;
    const double hy = reach.y + pad;
    const int x0 = std::max(static_cast<int>(std::floor(site.x - hx)), 0);
    const int y0 = std::max(static_cast<int>(std::floor(site.y - hy)), 0);
    const int x1 = std::min(static_cast<int>(std::ceil(site.x + hx)), image.width() - 1);
    const int y1 = std::min(static_cast<int>(std::ceil(site.y + hy)), image.height() - 1);
    const int w = x1 - x0 + 1;
    const int h = y1 - y0 + 1;
    if (w > ws.enter_.labelling().max_width() || h > ws.enter_.labelling().max_height()) {
      return Entry::full;
    }
    const bool well_inside = inside(image, site, reach, config.enter_margin_px + 2.0);
    const Entry missing = well_inside ? Entry::full : Entry::not_yet;
    if (w < 3 || h < 3) return missing;
    const ConstGrayView view = image.sub(x0, y0, w, h);
    if (detect_part(view, x0, y0, config.detector, ws.full_, ws.enter_) != DetectStatus::ok)
      return missing;
    const auto features = ws.enter_.features();
    const auto lines = ws.enter_.edge_lines();
    const Vec2 offset{static_cast<double>(x0), static_cast<double>(y0)};
    const double limit = tolerance * tolerance;
    for (std::size_t i = 0; i < features.size(); ++i) {
      const Vec2 d = features[i].centre_px + offset - site;
      if (dot(d, d) >= limit) continue;
      if (!std::all_of(lines[i].begin(), lines[i].end(),
                       [](const EdgeLine& l) { return l.valid(); })) {
        return Entry::full;  // another method's feature: the full detection refits it
      }
      Track t;
      std::copy(lines[i].begin(), lines[i].end(), t.lines);
      move(t.lines, offset);
      return join(t, feature_of(t), ws, count);
    }
    return missing;
  }

  static TrackStatus full(ConstGrayView image, const TrackingConfig& config, TrackingWorkspace& ws,
                          FallbackReason reason) noexcept {
    ws.reason_ = reason;
    ++ws.full_detections_;
    ws.detect_status_ = detect(image, config.detector, ws.full_);
    ws.track_count_ = 0;
    ws.feature_count_ = 0;
    ws.empty_count_ = 0;
    const double tolerance = neighbour_tolerance_px(config);
    const auto features = ws.full_.features();
    const auto lines = ws.full_.edge_lines();
    for (std::size_t i = 0; i < features.size(); ++i) {
      const Feature& f = features[i];
      if (ws.feature_count_ < ws.features_.size()) ws.features_[ws.feature_count_++] = f;
      Track track;
      track.blur_px = f.blur_px;  // and with it the window (NaN: measured by the first refit)
      // Edge-fit's lines are the track; other methods' features are refitted from their centre,
      // size and orientation.
      const bool fitted_lines = std::all_of(lines[i].begin(), lines[i].end(),
                                            [](const EdgeLine& l) { return l.valid(); });
      if (fitted_lines) {
        std::copy(lines[i].begin(), lines[i].end(), track.lines);
      } else {
        seed_lines(f, track.lines);
      }
      if (!fitted_lines &&
          (!refit(image, config, ws, track, 3) || !refit(image, config, ws, track, 1))) {
        // Not trackable: remembered as a site to skip, so that it does not look like one entering.
        if (ws.empty_count_ < ws.empty_sites_.size())
          ws.empty_sites_[ws.empty_count_++] = f.centre_px;
        continue;
      }
      const Feature fitted = feature_of(track);
      track.centre_px = fitted.centre_px;
      track.width_px = fitted.width_px;
      track.height_px = fitted.height_px;
      track.half_extent_px = half_extent(fitted, track.lines[kTop]);
      if (ws.track_count_ < ws.tracks_.size()) ws.tracks_[ws.track_count_++] = track;
    }
    // Sites next to a track, well inside the view, without a feature: missing features.
    const std::span<const Track> tracks{ws.tracks_.data(), ws.track_count_};
    grid_begin(ws, tracks.data(), tracks.size());
    for (const Track& t : tracks) {
      for (const Vec2 step :
           {config.lattice_x_px, -config.lattice_x_px, config.lattice_y_px, -config.lattice_y_px}) {
        // Well inside only: one nearer the border may be a feature the detector left out as
        // incomplete, which tracking must still pick up when it enters.
        const Vec2 site = t.centre_px + step;
        if (!inside(image, site, half_extent(t), config.enter_margin_px + 2.0)) {
          continue;
        }
        if (near_track(ws, tracks.data(), tracks.size(), site, tolerance) ||
            near_any({ws.empty_sites_.data(), ws.empty_count_}, site, tolerance)) {
          continue;
        }
        if (ws.empty_count_ < ws.empty_sites_.size()) ws.empty_sites_[ws.empty_count_++] = site;
      }
    }
    grid_end(ws, tracks.data(), tracks.size());
    return ws.detect_status_ == DetectStatus::ok ? TrackStatus::full_detection
                                                 : TrackStatus::detect_failed;
  }
};

TrackStatus track(ConstGrayView image, Vec2 shift, const TrackingConfig& config,
                  TrackingWorkspace& ws) noexcept {
  using A = TrackingAccess;
  if (ws.track_count_ == 0) return A::full(image, config, ws, FallbackReason::no_tracks);
  if (image.width() > ws.full_.labelling().max_width() ||
      image.height() > ws.full_.labelling().max_height() || image.width() < 3 ||
      image.height() < 3) {
    return A::full(image, config, ws, FallbackReason::no_tracks);
  }
  // Move the empty sites; forget those that left.
  std::size_t kept_empty = 0;
  for (std::size_t k = 0; k < ws.empty_count_; ++k) {
    const Vec2 site = ws.empty_sites_[k] + shift;
    if (A::inside(image, site, {}, 0.0)) ws.empty_sites_[kept_empty++] = site;
  }
  ws.empty_count_ = kept_empty;
  std::size_t next = 0;
  for (std::size_t k = 0; k < ws.track_count_; ++k) {
    const TrackingWorkspace::Track& old = ws.tracks_[k];
    const Vec2 predicted = old.centre_px + shift;
    if (!A::inside(image, predicted, A::half_extent(old), config.border_margin_px)) {
      continue;  // leaving the view
    }
    TrackingWorkspace::Track t = old;
    A::move(t.lines, shift);
    Feature f;
    if (const FallbackReason r = A::refit_checked(image, predicted, old, config, ws, t, f);
        r != FallbackReason::none) {
      return A::full(image, config, ws, r);
    }
    A::keep(t, f, ws, next);
  }
  // A feature entering: a site next to a track comes inside, with no track and not empty. It is
  // found where the track predicts it, or in a view around the site, and joins the tracks. Where
  // the site next to a track lies beyond the border, the sites one step across from it and one
  // further along are tried too: a turned strip's staggered rows leave the view through its long
  // sides, and a feature entering at a short side can have no lattice neighbour in view (at 12°,
  // the next one is 2x - y from the nearest track).
  const double tolerance = neighbour_tolerance_px(config);
  std::size_t count = next;  // the tracks and the features that entered (their sites too)
  A::grid_begin(ws, ws.next_.data(), count);
  A::Entry entry = A::Entry::not_yet;
  const auto empty_near = [&](Vec2 site) {
    return A::near_any({ws.empty_sites_.data(), ws.empty_count_}, site, tolerance);
  };
  // Whether `site` is a new feature's, sought and joined if so; false once the frame must be
  // detected whole.
  const auto try_site = [&](const TrackingWorkspace::Track& t, Vec2 site) {
    if (A::near_track(ws, ws.next_.data(), count, site, tolerance) || empty_near(site)) {
      return true;
    }
    const std::size_t before = count;
    entry = A::enter(image, site, t, config, ws, count, tolerance);
    if (entry == A::Entry::full) return false;
    if (count > before) A::grid_add(ws, ws.next_.data(), before);
    return true;
  };
  const Vec2 axes[2] = {config.lattice_x_px, config.lattice_y_px};
  for (std::size_t k = 0; k < count && entry != A::Entry::full; ++k) {
    const TrackingWorkspace::Track t = ws.next_[k];
    const Vec2 half = A::half_extent(t);
    const auto in_view = [&](Vec2 site) {
      return A::inside(image, site, half, config.enter_margin_px);
    };
    for (int a = 0; a < 4 && entry != A::Entry::full; ++a) {
      const Vec2 step = (a % 2 == 0 ? 1.0 : -1.0) * axes[a / 2];
      const Vec2 across = axes[1 - a / 2];
      // Over sites known to be empty (defects) to the next one, a few at most: a feature beyond
      // a defect has no track next to it.
      Vec2 site = t.centre_px + step;
      for (int hop = 0; hop < 3 && empty_near(site); ++hop) site = site + step;
      if (in_view(site)) {
        if (!try_site(t, site)) break;
        continue;
      }
      for (const Vec2 beyond : {t.centre_px + step, t.centre_px + 2.0 * step}) {
        for (const Vec2 other : {beyond + across, beyond - across}) {
          if (entry != A::Entry::full && in_view(other) && !try_site(t, other)) break;
        }
      }
    }
  }
  A::grid_end(ws, ws.next_.data(), count);
  if (entry == A::Entry::full) return A::full(image, config, ws, FallbackReason::feature_entering);
  next = count;
  if (next == 0) return A::full(image, config, ws, FallbackReason::no_tracks);
  std::copy(ws.next_.begin(), ws.next_.begin() + static_cast<std::ptrdiff_t>(next),
            ws.tracks_.begin());
  ws.track_count_ = next;
  ws.feature_count_ = next;
  ws.reason_ = FallbackReason::none;
  ws.detect_status_ = DetectStatus::ok;
  ++ws.tracked_frames_;
  return TrackStatus::tracked;
}

}  // namespace kiloservo::detect
