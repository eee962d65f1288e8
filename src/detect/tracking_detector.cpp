// SPDX-License-Identifier: MIT
#include "kiloservo/detect/tracking_detector.hpp"
#include "kiloservo/io/config_schema.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "kiloservo/detect/subpixel_edge.hpp"

namespace kiloservo::detect {
namespace {

enum { kTop = 0, kBottom = 1, kLeft = 2, kRight = 3 };
constexpr bool kAlongX[4] = {true, true, false, false};
constexpr bool kFeatureAfter[4] = {true, false, true, false};  // feature on the +t side

PixelLine profile(ConstGrayView image, bool along_x, int s) noexcept {
  if (along_x) return {image.data() + s, image.stride(), 0, image.height() - 1};
  return {image.row(s), 1, 0, image.width() - 1};
}

// Linear regression of a grey level along an edge.
struct LevelFit {
  double n = 0, s = 0, ss = 0, v = 0, sv = 0;
  void add(double at, double value) noexcept {
    n += 1;
    s += at;
    ss += at * at;
    v += value;
    sv += at * value;
  }
  // The level along the edge, v(s) = v0 + slope·s: linear when the samples span enough of it.
  struct Line {
    double v0;
    double slope;
    [[nodiscard]] double at(double where) const noexcept { return v0 + slope * where; }
  };
  [[nodiscard]] Line line() const noexcept {
    const double ms = s / n;
    const double mv = v / n;
    const double var = ss / n - ms * ms;
    if (n < 8 || var < 4.0) return {mv, 0.0};
    const double slope = (sv / n - ms * mv) / var;
    return {mv - slope * ms, slope};
  }
};

std::array<Vec2, 4> corners_of(const EdgeLine* l) noexcept {  // TL, TR, BL, BR
  return {intersect(l[kTop], l[kLeft]), intersect(l[kTop], l[kRight]),
          intersect(l[kBottom], l[kLeft]), intersect(l[kBottom], l[kRight])};
}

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

TrackingWorkspace::TrackingWorkspace(const TrackingConfig& config, int max_width, int max_height)
    : full_(config.detector, max_width, max_height),
      tracks_(static_cast<std::size_t>(std::max(config.detector.max_features, 1))),
      next_(tracks_.size()),
      empty_sites_(4 * tracks_.size()),
      features_(tracks_.size()) {
  const auto n = static_cast<std::size_t>(std::max(max_width, max_height) + 1);
  for (auto* v : {&s_, &t_, &half_, &sums_, &lengths_, &outside_}) v->resize(4 * n);
  scratch_.resize(n);
  inlier_.resize(n);
}

struct TrackingAccess {
  using Track = TrackingWorkspace::Track;

  // One pass of area edge points along the straight part of each edge, every `step` px, and
  // robust lines through them: `lines` in, refitted lines out.
  static bool refit(ConstGrayView image, const TrackingConfig& config, TrackingWorkspace& ws,
                    EdgeLine* lines, int step) noexcept {
    const auto c = corners_of(lines);
    const double h = config.detector.edge_window_px;
    const double m = config.detector.corner_margin_px;
    const std::size_t stride = ws.s_.size() / 4;
    std::array<LevelFit, 4> substrate{}, feature{};
    std::array<std::size_t, 4> counts{};
    const double ends[4][2] = {
        {c[0].x, c[1].x}, {c[2].x, c[3].x}, {c[0].y, c[2].y}, {c[1].y, c[3].y}};
    for (std::size_t e = 0; e < 4; ++e) {
      const bool along_x = kAlongX[e];
      const int limit = (along_x ? image.width() : image.height()) - 1;
      if (!(std::isfinite(ends[e][0]) && std::isfinite(ends[e][1]))) return false;
      const int s_lo = std::max(static_cast<int>(std::ceil(ends[e][0] + m)), 0);
      const int s_hi = std::min(static_cast<int>(std::floor(ends[e][1] - m)), limit);
      const int away = kFeatureAfter[e] ? -1 : 1;
      double* s = ws.s_.data() + stride * e;
      double* t = ws.t_.data() + stride * e;
      double* half = ws.half_.data() + stride * e;
      double* sums = ws.sums_.data() + stride * e;
      double* lengths = ws.lengths_.data() + stride * e;
      double* outside = ws.outside_.data() + stride * e;
      std::size_t n = 0;
      // The fast path: every window and level pixel of the edge inside the image, and a window of
      // a whole number of pixels (2h = m): m − 1 whole pixels and two partial ones that add to 1.
      const int across = (along_x ? image.height() : image.width()) - 1;
      const double t_a = lines[e].at(s_lo), t_b = lines[e].at(s_hi);
      const int whole_m = static_cast<int>(2.0 * h);
      if (whole_m == 2.0 * h && std::min(t_a, t_b) - h - 3.0 >= 0.0 &&
          std::max(t_a, t_b) + h + 3.0 <= across && s_hi - s_lo + 1 <= static_cast<int>(stride)) {
        const std::ptrdiff_t along = along_x ? 1 : image.stride();   // next k
        const std::ptrdiff_t step_u = along_x ? image.stride() : 1;  // next u
        const std::uint8_t* base = image.data();
        LevelFit& sub = substrate[e];
        LevelFit& fea = feature[e];
        for (int k = s_lo; k <= s_hi; k += step) {
          const double t0 = lines[e].at(k);
          const double lo = t0 - h;
          const int u0 = floor_int(lo + 0.5);
          const double w0 = u0 + 0.5 - lo;
          const std::uint8_t* q = base + k * along + u0 * step_u;
          int whole = 0;
          for (int i = 1; i < whole_m; ++i) whole += q[i * step_u];
          s[n] = k;
          t[n] = t0;
          half[n] = h;
          sums[n] = w0 * q[0] + whole + (1.0 - w0) * q[whole_m * step_u];
          lengths[n] = 2.0 * h;
          outside[n] = 0.0;
          ++n;
          const std::uint8_t* line0 = base + k * along;
          const int ub = floor_int(t0 + away * (h + 1.0) + 0.5);
          const int uf = floor_int(t0 - away * (h + 1.0) + 0.5);
          const double b2 = line0[ub * step_u] + line0[(ub + away) * step_u];
          const double f2 = line0[uf * step_u] + line0[(uf - away) * step_u];
          sub.n += 2.0;
          sub.s += 2.0 * k;
          sub.ss += 2.0 * k * k;
          sub.v += b2;
          sub.sv += k * b2;
          fea.n += 2.0;
          fea.s += 2.0 * k;
          fea.ss += 2.0 * k * k;
          fea.v += f2;
          fea.sv += k * f2;
        }
        counts[e] = n;
        continue;
      }
      for (int k = s_lo; k <= s_hi && n < stride; k += step) {
        const PixelLine line = profile(image, along_x, k);
        const double t0 = lines[e].at(k);
        const double hk = std::min({h, t0 + 0.5, line.last + 0.5 - t0});
        if (hk < 0.5) continue;
        const WindowSum sum = window_sum(line, t0 - hk, t0 + hk);
        s[n] = k;
        t[n] = t0;
        half[n] = hk;
        sums[n] = sum.inside;
        lengths[n] = sum.inside_length;
        outside[n] = sum.outside_length;
        ++n;
        const int ub = floor_int(t0 + away * (h + 1.0) + 0.5);
        const int uf = floor_int(t0 - away * (h + 1.0) + 0.5);
        for (int j = 0; j < 2; ++j) {
          if (line.inside(ub + away * j)) substrate[e].add(k, line.at(ub + away * j));
          if (line.inside(uf - away * j)) feature[e].add(k, line.at(uf - away * j));
        }
      }
      counts[e] = n;
    }
    for (std::size_t e = 0; e < 4; ++e) {
      const std::size_t n = counts[e];
      if (n < 3) return false;
      const std::size_t other = kAlongX[e] ? 2 : 0;  // the perpendicular pair lends its levels
      const LevelFit* sub = &substrate[e];
      const LevelFit* fea = &feature[e];
      if (sub->n < 2)
        sub = substrate[other].n >= substrate[other + 1].n ? &substrate[other]
                                                           : &substrate[other + 1];
      if (fea->n < 2)
        fea = feature[other].n >= feature[other + 1].n ? &feature[other] : &feature[other + 1];
      if (sub->n < 1 || fea->n < 1) return false;
      const bool own_sub = sub == &substrate[e];
      const bool own_fea = fea == &feature[e];
      double* s = ws.s_.data() + stride * e;
      double* t = ws.t_.data() + stride * e;
      const double* half = ws.half_.data() + stride * e;
      const double* sums = ws.sums_.data() + stride * e;
      const double* lengths = ws.lengths_.data() + stride * e;
      const double* outside = ws.outside_.data() + stride * e;
      const LevelFit::Line b_line = own_sub ? sub->line() : LevelFit::Line{sub->v / sub->n, 0.0};
      const LevelFit::Line f_line = own_fea ? fea->line() : LevelFit::Line{fea->v / fea->n, 0.0};
      for (std::size_t i = 0; i < n; ++i) {
        const double b = b_line.at(s[i]);
        const double f = f_line.at(s[i]);
        if (std::abs(f - b) < 1.0) return false;
        const WindowSum sum{sums[i], lengths[i], outside[i]};
        t[i] = area_edge_position(sum, t[i] - half[i], t[i] + half[i], b, f, kFeatureAfter[e]);
      }
      lines[e] = fit_edge_line({s, n}, {t, n}, {ws.inlier_.data(), n}, {ws.scratch_.data(), n});
      if (lines[e].inliers < 3) return false;
    }
    return true;
  }

  static Feature feature_of(const EdgeLine* lines) noexcept {
    const auto c = corners_of(lines);
    Feature f;
    f.centre_px = 0.25 * (c[0] + c[1] + c[2] + c[3]);
    f.width_px = 0.5 * (norm(c[1] - c[0]) + norm(c[3] - c[2]));
    f.height_px = 0.5 * (norm(c[2] - c[0]) + norm(c[3] - c[1]));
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

  static bool inside(ConstGrayView image, Vec2 centre, double hx, double hy,
                     double margin) noexcept {
    return centre.x - hx - margin >= -0.5 && centre.x + hx + margin <= image.width() - 0.5 &&
           centre.y - hy - margin >= -0.5 && centre.y + hy + margin <= image.height() - 0.5;
  }

  static bool near_any(std::span<const Track> tracks, Vec2 p, double tolerance) noexcept {
    for (const Track& t : tracks) {
      if (norm(t.centre_px - p) < tolerance) return true;
    }
    return false;
  }
  static bool near_any(std::span<const Vec2> points, Vec2 p, double tolerance) noexcept {
    for (const Vec2& q : points) {
      if (norm(q - p) < tolerance) return true;
    }
    return false;
  }

  static TrackStatus full(ConstGrayView image, const TrackingConfig& config, TrackingWorkspace& ws,
                          FallbackReason reason) noexcept {
    ws.reason_ = reason;
    ++ws.full_detections_;
    ws.detect_status_ = detect(image, config.detector, ws.full_);
    ws.track_count_ = 0;
    ws.feature_count_ = 0;
    ws.empty_count_ = 0;
    const double tolerance = 0.3 * std::min(norm(config.lattice_x_px), norm(config.lattice_y_px));
    for (const Feature& f : ws.full_.features()) {
      if (ws.feature_count_ < ws.features_.size()) ws.features_[ws.feature_count_++] = f;
      Track track;
      seed_lines(f, track.lines);
      if (!refit(image, config, ws, track.lines, 3) || !refit(image, config, ws, track.lines, 1)) {
        // Not trackable: remembered as a site to skip, so that it does not look like one entering.
        if (ws.empty_count_ < ws.empty_sites_.size())
          ws.empty_sites_[ws.empty_count_++] = f.centre_px;
        continue;
      }
      const Feature fitted = feature_of(track.lines);
      track.centre_px = fitted.centre_px;
      track.width_px = fitted.width_px;
      track.height_px = fitted.height_px;
      if (ws.track_count_ < ws.tracks_.size()) ws.tracks_[ws.track_count_++] = track;
    }
    // Sites next to a track, well inside the view, without a feature: missing features.
    const std::span<const Track> tracks{ws.tracks_.data(), ws.track_count_};
    for (const Track& t : tracks) {
      for (const Vec2 step :
           {config.lattice_x_px, -config.lattice_x_px, config.lattice_y_px, -config.lattice_y_px}) {
        // Well inside only: one nearer the border may be a feature the detector left out as
        // incomplete, which tracking must still pick up when it enters.
        const Vec2 site = t.centre_px + step;
        if (!inside(image, site, 0.5 * t.width_px, 0.5 * t.height_px,
                    config.enter_margin_px + 2.0)) {
          continue;
        }
        if (near_any(tracks, site, tolerance) ||
            near_any({ws.empty_sites_.data(), ws.empty_count_}, site, tolerance)) {
          continue;
        }
        if (ws.empty_count_ < ws.empty_sites_.size()) ws.empty_sites_[ws.empty_count_++] = site;
      }
    }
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
    if (A::inside(image, site, 0.0, 0.0, 0.0)) ws.empty_sites_[kept_empty++] = site;
  }
  ws.empty_count_ = kept_empty;
  std::size_t next = 0;
  for (std::size_t k = 0; k < ws.track_count_; ++k) {
    const TrackingWorkspace::Track& old = ws.tracks_[k];
    const Vec2 predicted = old.centre_px + shift;
    if (!A::inside(image, predicted, 0.5 * old.width_px, 0.5 * old.height_px,
                   config.border_margin_px)) {
      continue;  // leaving the view
    }
    TrackingWorkspace::Track t = old;
    for (int e = 0; e < 4; ++e) {
      EdgeLine& l = t.lines[e];
      l.c0 += kAlongX[e] ? shift.y : shift.x;
      l.s_ref += kAlongX[e] ? shift.x : shift.y;
    }
    if (!A::refit(image, config, ws, t.lines, 1)) {
      return A::full(image, config, ws, FallbackReason::fit_failed);
    }
    Feature f = A::feature_of(t.lines);
    if (norm(f.centre_px - predicted) > config.recentre_px) {
      if (!A::refit(image, config, ws, t.lines, 1)) {
        return A::full(image, config, ws, FallbackReason::fit_failed);
      }
      f = A::feature_of(t.lines);
    }
    if (norm(f.centre_px - predicted) > config.max_shift_error_px) {
      return A::full(image, config, ws, FallbackReason::shift_error);
    }
    if (std::abs(f.width_px - old.width_px) > config.max_size_change_px ||
        std::abs(f.height_px - old.height_px) > config.max_size_change_px) {
      return A::full(image, config, ws, FallbackReason::size_change);
    }
    if (f.quality_px > config.max_quality_px) {
      return A::full(image, config, ws, FallbackReason::quality);
    }
    t.centre_px = f.centre_px;
    t.width_px = f.width_px;
    t.height_px = f.height_px;
    ws.next_[next] = t;
    ws.features_[next] = f;
    ++next;
  }
  // A feature entering: a site next to a track comes inside, with no track and not empty.
  const std::span<const TrackingWorkspace::Track> tracks{ws.next_.data(), next};
  const double tolerance = 0.3 * std::min(norm(config.lattice_x_px), norm(config.lattice_y_px));
  for (const auto& t : tracks) {
    for (const Vec2 step :
         {config.lattice_x_px, -config.lattice_x_px, config.lattice_y_px, -config.lattice_y_px}) {
      const Vec2 site = t.centre_px + step;
      if (!A::inside(image, site, 0.5 * t.width_px, 0.5 * t.height_px, config.enter_margin_px)) {
        continue;
      }
      if (A::near_any(tracks, site, tolerance) ||
          A::near_any({ws.empty_sites_.data(), ws.empty_count_}, site, tolerance)) {
        continue;
      }
      return A::full(image, config, ws, FallbackReason::feature_entering);
    }
  }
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
