// SPDX-License-Identifier: MIT
#include "kiloservo/detect/feature_detector.hpp"
#include "kiloservo/io/config_schema.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "edge_pass.hpp"
#include "kiloservo/detect/edge_fit.hpp"
#include "kiloservo/detect/paper_centre.hpp"
#include "kiloservo/detect/subpixel_edge.hpp"

namespace kiloservo::detect {

const char* to_string(DetectStatus status) noexcept {
  switch (status) {
    case DetectStatus::ok:
      return "ok";
    case DetectStatus::image_too_small:
      return "image smaller than 3 x 3 px";
    case DetectStatus::image_too_large:
      return "image larger than the detector's workspace";
    case DetectStatus::too_many_blobs:
      return "too many blobs (noise?): features may be missing";
    case DetectStatus::too_many_features:
      return "more features than max_features";
  }
  return "unknown";
}

namespace {

// Every numeric field with its range and a line for the config file: validate() checks them and
// bind() makes them the [detect] keys, from this one list.
template <class C, class F>
void for_each_field(C& c, F&& f) {
  f("histogram_row_step", c.histogram_row_step, 1, 16, "Otsu's histogram: every n-th row");
  f("histogram_column_step", c.histogram_column_step, 1, 16,
    "Otsu's histogram: every n-th pixel of a row");
  f("min_contrast_grey", c.min_contrast_grey, 0, 255,
    "features need Otsu's class means this far apart, grey levels");
  f("min_separation", c.min_separation, 0, 1e6, "... and this many pooled standard deviations");
  f("min_area_px", c.min_area_px, 1, 1e9, "smallest blob, px");
  f("min_size_px", c.min_size_px, 1, 1e6, "smallest blob width and height, px");
  f("min_fill", c.min_fill, 0, 1, "blob area / box area at least (merged blobs)");
  f("size_tolerance", c.size_tolerance, 0, 10,
    "box width and height within this fraction of the expected");
  f("expected_width_px", c.expected_width_px, 0, 1e6,
    "expected box width, px; 0: the median of the frame's blobs");
  f("expected_height_px", c.expected_height_px, 0, 1e6,
    "expected box height, px; 0: the median of the frame's blobs");
  f("edge_window_px", c.edge_window_px, 1, 8,
    "edge-fit: half width of the window across an edge, px; wider where the blur needs it");
  f("max_edge_window_px", c.max_edge_window_px, 1, 8,
    "edge-fit: ... up to this (edge_window_px: a fixed window)");
  f("border_size_tolerance", c.border_size_tolerance, 0, 10,
    "edge-fit: a feature near the border needs the others' size within this fraction");
  f("corner_margin_px", c.corner_margin_px, 0, 32,
    "edge-fit: edge points this close to a corner are not used, px");
  f("max_quality_px", c.max_quality_px, 0.01, 1e6,
    "edge-fit: fits whose points scatter more about their lines are dropped, px");
  f("max_features", c.max_features, 1, 1 << 20, "most features a frame may hold");
  f("max_edge_points", c.max_edge_points, 0, 1 << 26, "edge points kept for overlays");
}

}  // namespace

Error validate(const DetectorConfig& c) {
  Error errors;
  for_each_field(c, [&errors](const char* name, auto value, double lo, double hi, const char*) {
    io::check_bounds(errors, std::string("detect: ") + name, value, io::Bounds{lo, hi});
  });
  if (errors.empty() && c.max_edge_window_px < c.edge_window_px) {
    errors.add("detect: max_edge_window_px = " + io::format_number(c.max_edge_window_px) +
               ": must be at least edge_window_px (" + io::format_number(c.edge_window_px) + ")");
  }
  return errors;
}

void bind(io::ConfigSchema& schema, DetectorConfig& config) {
  for_each_field(config,
                 [&schema](const char* name, auto& value, double lo, double hi, const char* doc) {
                   schema.add(std::string("detect.") + name, &value, io::Bounds{lo, hi}, doc);
                 });
}

bool enough_contrast(const OtsuResult& otsu, const DetectorConfig& config) noexcept {
  return otsu.contrast() >= config.min_contrast_grey && otsu.separation() >= config.min_separation;
}

DetectorWorkspace::DetectorWorkspace(const DetectorConfig& config, int max_width, int max_height)
    : labelling_(max_width, max_height, std::max(4 * config.max_features, 4096)),
      windows_(config.edge_window_px, config.max_edge_window_px),
      shading_(max_width, max_height),
      features_(static_cast<std::size_t>(std::max(config.max_features, 1))),
      lines_(features_.size()),
      points_(static_cast<std::size_t>(std::max(config.max_edge_points, 0))),
      sizes_(static_cast<std::size_t>(std::max(4 * config.max_features, 4096))),
      fitted_(2 * features_.size()) {
  const auto n = static_cast<std::size_t>(std::max(max_width, max_height) + 1);
  for (auto* v : {&s_, &t_, &sums_, &outside_, &substrate_}) v->resize(4 * n);
  scratch_.resize(n);
  inlier_.resize(n);
  grey_.resize(13 * n);
  d_.resize(4 * n);
  residual_f_.resize(n);
}

namespace {

// Which side the feature is on, and whether the edge runs along x (top, bottom) or y.
struct EdgeSide {
  bool along_x;
  bool feature_after;  // feature on the +t side
};
constexpr std::array<EdgeSide, 4> kEdges = {{
    {true, true},    // top
    {true, false},   // bottom
    {false, true},   // left
    {false, false},  // right
}};
enum { kTop = 0, kBottom = 1, kLeft = 2, kRight = 3 };

using pass::profile;

// A corner shift of the dense pass beyond which its windows are re-centred and it runs again.
// Measured with detect_accuracy: at 0.2 px the noisy scenes' RMS is 2e-4 to 5e-4 px lower than at
// 0.1 px (a second pass, centred on the first's line, centres its windows on that line's noise)
// and the vignetting RMS 2e-4 px higher, and detect_benchmark's default frame takes 36.3 → 34.7
// µs. At 0.3 px the vignetting RMS grows by 4e-4 px.
constexpr double kRecentrePx = 0.2;

// px from a box to the farthest level pixel of a coarse line's window of half width h.
int border_reach(double window_px) noexcept { return static_cast<int>(std::ceil(window_px)) + 4; }

bool near_border(const Box& box, int reach, ConstGrayView image) noexcept {
  return box.x < reach || box.y < reach || box.x + box.width + reach > image.width() ||
         box.y + box.height + reach > image.height();
}

struct FeatureFit {
  std::array<EdgeLine, 4> lines;
  std::array<int, 4> first{};  // index range of each edge's points in the scratch arrays
  std::array<int, 4> count{};
  pass::Crowding crowding;  // measured by the first pass, kept by the next
  pass::Blur blur;          // likewise
};

class EdgeFitter {
 public:
  // `field`: the shading's levels where the threshold follows it (else nullptr), the image's
  // pixel (0, 0) at its (x0, y0).
  EdgeFitter(ConstGrayView image, const DetectorConfig& config, const pass::Levels& global,
             bool brighter, const pass::Scratch& scratch, const EdgeWindows& windows,
             const ShadingField* field, int x0, int y0) noexcept
      : image_(image),
        global_(global),
        field_(field),
        x0_(x0),
        y0_(y0),
        margin_(config.corner_margin_px),
        brighter_(brighter),
        scratch_(scratch),
        windows_(windows),
        smallest_(image, windows.smallest().window_px(), margin_, scratch, &windows.smallest()) {}

  // Coarse lines from the level crossings on the central half of each edge: of the global
  // mid-level, or the shading's level at the middle of the edge. First the box's central half.
  // On a rotated feature that half can reach past the ends of the short edges (those of a 71 × 26
  // px rectangle beyond ±7°: their rows then cross the long edges, while the long edges' half
  // stays on them up to ±40°). So an edge whose profiles did not lie well inside its span between
  // the corners, as the lines place them, is measured again on the central half of that span:
  // first the short pair (the box is wider than high where the pair along x is the long one),
  // whose ends along the long lines are nearly right even where its own lines are not, then any.
  bool coarse(const Box& box, FeatureFit& fit) noexcept {
    std::array<std::array<int, 2>, 4> used{};
    for (std::size_t e = 0; e < 4; ++e) {
      const EdgeSide side = kEdges[e];
      const int length = side.along_x ? box.width : box.height;
      const int origin = side.along_x ? box.x : box.y;
      used[e] = {origin + length / 4, origin + (3 * length) / 4};
      if (!coarse_edge(box, e, used[e][0], used[e][1], origin + 0.5 * (length - 1), fit.lines[e])) {
        return false;
      }
    }
    // Straight lines (every crossing kept, within 0.5 px) within tan θ = short / (6 long) of
    // the axes, as the box's sides give the sides: the central half of each edge lies inside it
    // (short edges up to short / (3 long)), no check. A box half that reached past an edge's end
    // bends the crossings: a square at 35° gave near-level lines through V-shaped crossings.
    const double aligned =
        std::min(box.width, box.height) / (6.0 * std::max(box.width, box.height));
    bool rotated = false;
    for (const EdgeLine& line : fit.lines) {
      rotated = rotated || !(std::abs(line.c1) <= aligned && line.inliers == line.points &&
                             line.rms_px <= 0.5);
    }
    if (!rotated) return true;
    const bool long_along_x = box.width >= box.height;
    for (int round = 0; round < 3; ++round) {
      const std::array<Vec2, 4> c = corners_of(fit);  // TL, TR, BL, BR
      const double ends[4][2] = {
          {c[0].x, c[1].x}, {c[2].x, c[3].x}, {c[0].y, c[2].y}, {c[1].y, c[3].y}};
      bool again = false;
      for (std::size_t e = 0; e < 4; ++e) {
        const EdgeSide side = kEdges[e];
        if (round == 0 && side.along_x == long_along_x) continue;
        const int origin = side.along_x ? box.x : box.y;
        const int last = origin + (side.along_x ? box.width : box.height) - 1;
        const double a = std::min(ends[e][0], ends[e][1]);
        const double b = std::max(ends[e][0], ends[e][1]);
        if (!(std::isfinite(a) && std::isfinite(b))) return false;
        const double span = b - a;
        if (used[e][0] >= a + span / 8 && used[e][1] <= b - span / 8) continue;
        const int lo = std::clamp(static_cast<int>(std::ceil(a + span / 4)), origin, last);
        const int hi = std::clamp(static_cast<int>(std::floor(a + 3 * span / 4)), origin, last);
        if (hi - lo < 2) return false;
        used[e] = {lo, hi};
        if (!coarse_edge(box, e, lo, hi, 0.5 * (lo + hi), fit.lines[e])) return false;
        again = true;
      }
      if (!again && round > 0) break;
    }
    return true;
  }

  // One edge's coarse line from the profiles k = lo .. hi (some 9 of them), the shading's level
  // taken at `along`.
  bool coarse_edge(const Box& box, std::size_t e, int lo, int hi, double along,
                   EdgeLine& line) noexcept {
    const EdgeSide side = kEdges[e];
    const int near = side.along_x ? box.y : box.x;
    const int extent = side.along_x ? box.height : box.width;
    const int from = side.feature_after ? near - 2 : near + extent + 1;
    double level = 0.5 * (global_.substrate + global_.feature);
    if (field_ != nullptr) {
      const double across = side.feature_after ? near : near + extent - 1;
      level = side.along_x ? field_->level_at(x0_ + along, y0_ + across)
                           : field_->level_at(x0_ + across, y0_ + along);
    }
    const int to = near + extent / 2;
    const int dir = side.feature_after ? 1 : -1;
    double* s = scratch_.s + scratch_.stride * e;
    double* t = scratch_.t + scratch_.stride * e;
    std::size_t n = 0;
    const int step = std::max((hi - lo) / 8, 1);
    for (int k = lo; k <= hi; k += step) {
      const double c =
          level_crossing(profile(image_, side.along_x, k), from, to, dir, level, brighter_);
      if (std::isnan(c)) continue;
      s[n] = k;
      t[n++] = c;
    }
    if (n < 2) return false;
    line = fit_edge_line({s, n}, {t, n}, {scratch_.inlier, n}, {scratch_.residual, n});
    return line.valid();
  }

  // The edge points and lines from the coarse lines, with the smallest window; then, where the
  // blur that this measured asks for another one, again from these lines with that
  // (edge_window.hpp), the neighbours beyond each edge measured anew (the level regions moved).
  bool measure(const Box& box, FeatureFit& fit) noexcept {
    const PixelLocking* last = nullptr;
    return run_with_blur_window(windows_, fit.blur.sigma_px, [&](const PixelLocking& window) {
      if (last != nullptr) fit.crowding = {};
      last = &window;
      if (&window == &windows_.smallest()) return measure_with(smallest_, box, fit);
      pass::EdgePass wider(image_, window.window_px(), margin_, scratch_, &window);
      return measure_with(wider, box, fit);
    });
  }

  // One window's passes. A feature whose windows or level pixels may reach the image border gets
  // a sparse pass first that re-centres the windows (the border's shrunk windows make the
  // positions depend on the window centre, and the dense pass from the coarse lines is measurably
  // worse there: detect_accuracy, rotation -2°). Elsewhere the dense pass starts from the given
  // lines and runs again from its own where a corner moved by more than kRecentrePx.
  bool measure_with(pass::EdgePass& edge_pass, const Box& box, FeatureFit& fit) noexcept {
    const auto refine = [&](int step, bool keep_points) {
      return edge_pass.run(fit.lines.data(), step, &global_, fit.first, fit.count, fit.crowding,
                           fit.blur, keep_points);
    };
    if (near_border(box, border_reach(edge_pass.window_px()), image_)) {
      // Every third profile, or fewer apart on a small feature (at least 3 points an edge).
      const int sparse = std::clamp(std::min(box.width, box.height) / 8, 1, 3);
      return refine(sparse, false) && refine(1, true);
    }
    const std::array<Vec2, 4> before = corners_of(fit);
    if (!refine(1, true)) return false;
    const std::array<Vec2, 4> after = corners_of(fit);
    bool again = edge_pass.bordered();
    for (std::size_t q = 0; q < 4 && !again; ++q) {
      const Vec2 moved = after[q] - before[q];
      again = dot(moved, moved) > kRecentrePx * kRecentrePx;
    }
    return !again || refine(1, true);
  }

  static std::array<Vec2, 4> corners_of(const FeatureFit& fit) noexcept {
    return pass::corners_of(fit.lines.data());
  }

  [[nodiscard]] const double* s() const noexcept { return scratch_.s; }
  [[nodiscard]] const double* t() const noexcept { return scratch_.t; }

 private:
  ConstGrayView image_;
  pass::Levels global_;
  const ShadingField* field_;
  int x0_, y0_;
  double margin_;  // corner_margin_px
  bool brighter_;
  pass::Scratch scratch_;
  const EdgeWindows& windows_;
  pass::EdgePass smallest_;  // the first pass's, set up once a frame
};

int median(std::span<int> values) noexcept {
  auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

bool within(int value, int expected, double tolerance) noexcept {
  return std::abs(value - expected) <= tolerance * expected + 0.5;
}

}  // namespace

struct DetectorAccess {
  // Drops the features near the image border whose fitted size is not the frame's
  // (DetectorConfig::border_size_tolerance) or whose corner lies in the outer half of the
  // border pixels, counting them as incomplete; no size to compare with fewer than 3 features
  // clear of the border.
  static void drop_cut(ConstGrayView image, const DetectorConfig& c,
                       DetectorWorkspace& ws) noexcept {
    const int reach = border_reach(c.edge_window_px);
    const std::size_t half = ws.fitted_.size() / 2;
    std::size_t n = 0;
    for (std::size_t i = 0; i < ws.feature_count_; ++i) {
      const Feature& f = ws.features_[i];
      if (near_border(f.box, reach, image)) continue;
      ws.fitted_[n] = f.width_px;
      ws.fitted_[half + n] = f.height_px;
      ++n;
    }
    const bool compare = n >= 3;
    const auto median_of = [n](double* v) {
      std::nth_element(v, v + n / 2, v + n);
      return v[n / 2];
    };
    const double width = compare ? median_of(ws.fitted_.data()) : 0.0;
    const double height = compare ? median_of(ws.fitted_.data() + half) : 0.0;
    const auto agrees = [&c, compare](double size, double expected) {
      return !compare ||
             std::abs(size - expected) <= std::max(0.5, c.border_size_tolerance * expected);
    };
    // A fitted corner in the outer half of the border pixels: the edge's transition lies as much
    // outside the image as inside, it cannot tell its own from a cut.
    const auto corners_inside = [&image](const std::array<EdgeLine, 4>& lines) {
      for (const Vec2& q : pass::corners_of(lines.data())) {
        if (!(q.x >= 0.0 && q.y >= 0.0 && q.x <= image.width() - 1.0 &&
              q.y <= image.height() - 1.0)) {
          return false;
        }
      }
      return true;
    };
    std::size_t kept = 0;
    for (std::size_t i = 0; i < ws.feature_count_; ++i) {
      const Feature& f = ws.features_[i];
      if (near_border(f.box, reach, image) &&
          !(agrees(f.width_px, width) && agrees(f.height_px, height) &&
            corners_inside(ws.lines_[i]))) {
        ++ws.rejected_incomplete_;
        continue;
      }
      ws.features_[kept] = f;
      ws.lines_[kept++] = ws.lines_[i];
    }
    ws.feature_count_ = kept;
  }

  // detect(), with the levels of `levels` (detect_part(): the image is its frame's part at
  // (x0, y0)) or the image's own (nullptr).
  static DetectStatus detect(ConstGrayView image, const DetectorConfig& config,
                             const DetectorWorkspace* levels, int x0, int y0,
                             DetectorWorkspace& ws) noexcept;

  // Gates the last labelling; returns the number of accepted blobs, marking them in sizes_.
  static int accepted(DetectorWorkspace& ws, const DetectorConfig& c, bool count_only) noexcept {
    const auto blobs = ws.labelling_.blobs();
    // A blob is incomplete where 2 or more of its pixels lie side by side along the border. A
    // feature the border cuts reaches it with its whole side; one just inside it may have a pixel
    // of noise there, joined to it, at a low contrast (detect_accuracy's "contrast 20 grey" lost
    // 0.6 % of its features when one pixel made a blob incomplete), and two side by side are
    // rarer by that probability again. Edge-fit then tells a cut feature by its fitted edges
    // (drop_cut()); the paper method, which has only the box, keeps one pixel as its rule.
    const int border_limit = c.method == Method::paper ? 1 : 2;
    const auto incomplete = [border_limit](const Blob& b) { return b.border_px >= border_limit; };
    const auto candidate = [&c, &incomplete](const Blob& b) {
      if (incomplete(b)) return false;
      if (b.area_px < c.min_area_px) return false;
      if (b.box.width < c.min_size_px || b.box.height < c.min_size_px) return false;
      const double fill =
          static_cast<double>(b.area_px) / (static_cast<double>(b.box.width) * b.box.height);
      return fill >= c.min_fill;
    };
    std::size_t n = 0;
    const std::size_t half = ws.sizes_.size() / 2;
    for (const Blob& b : blobs) {
      if (!candidate(b) || n >= half) continue;
      ws.sizes_[n] = b.box.width;
      ws.sizes_[half + n] = b.box.height;
      ++n;
    }
    // Without candidates nothing is accepted, but the marks and counts are still this frame's (a
    // return here left the last frame's marks: its accepted blob numbers were fitted again).
    const int expected_w = c.expected_width_px > 0 ? c.expected_width_px
                           : n > 0                 ? median({ws.sizes_.data(), n})
                                                   : 0;
    const int expected_h = c.expected_height_px > 0 ? c.expected_height_px
                           : n > 0                  ? median({ws.sizes_.data() + half, n})
                                                    : 0;
    int accepted = 0;
    int incomplete_count = 0;
    int rejected = 0;
    std::size_t k = 0;
    for (const Blob& b : blobs) {
      bool ok = n > 0 && candidate(b) && within(b.box.width, expected_w, c.size_tolerance) &&
                within(b.box.height, expected_h, c.size_tolerance);
      if (incomplete(b)) {
        ++incomplete_count;
      } else if (!ok && b.area_px >= c.min_area_px) {
        ++rejected;
      }
      if (!count_only && k < ws.sizes_.size()) ws.sizes_[k] = ok ? 1 : 0;
      ++k;
      accepted += ok ? 1 : 0;
    }
    if (!count_only) {
      ws.rejected_incomplete_ = incomplete_count;
      ws.rejected_size_ = rejected;
    }
    return accepted;
  }
};

DetectStatus detect(ConstGrayView image, const DetectorConfig& config,
                    DetectorWorkspace& ws) noexcept {
  return DetectorAccess::detect(image, config, nullptr, 0, 0, ws);
}

DetectStatus detect_part(ConstGrayView part, int x0, int y0, const DetectorConfig& config,
                         const DetectorWorkspace& levels, DetectorWorkspace& ws) noexcept {
  return DetectorAccess::detect(part, config, &levels, x0, y0, ws);
}

namespace {

// A shading field's thresholds for the rows of a part of its frame at (x0, y0).
class FieldRows final : public RowThresholds {
 public:
  FieldRows(const ShadingField& field, int x0, int y0, int width) noexcept
      : field_(field), x0_(x0), y0_(y0), width_(width) {}
  void fill(int y, std::uint8_t* out) const noexcept override {
    field_.row_thresholds(y0_ + y, x0_, width_, out);
  }

 private:
  const ShadingField& field_;
  int x0_, y0_, width_;
};

}  // namespace

DetectStatus DetectorAccess::detect(ConstGrayView image, const DetectorConfig& config,
                                    const DetectorWorkspace* levels, int x0, int y0,
                                    DetectorWorkspace& ws) noexcept {
  ws.feature_count_ = 0;
  ws.point_count_ = 0;
  ws.rejected_incomplete_ = 0;
  ws.rejected_size_ = 0;
  ws.failed_fits_ = 0;
  ws.saturated_px_ = 0;
  if (image.width() < 3 || image.height() < 3) return DetectStatus::image_too_small;
  if (image.width() > ws.labelling_.max_width() || image.height() > ws.labelling_.max_height()) {
    return DetectStatus::image_too_large;
  }
  if (levels == nullptr) {
    if (config.method == Method::edge_fit) {
      ws.shading_.sample(image, config.histogram_row_step, config.histogram_column_step,
                         ws.histogram_);
    } else {
      compute_histogram(image, config.histogram_row_step, config.histogram_column_step,
                        ws.histogram_);
    }
    ws.saturated_px_ = static_cast<int>(ws.histogram_[255]) * config.histogram_row_step *
                       config.histogram_column_step;
    ws.otsu_ = otsu_threshold(ws.histogram_);
  } else {
    ws.otsu_ = levels->otsu_;
  }
  // The threshold: the global one, or (edge_fit; the paper thresholds globally, as written) the
  // shading's.
  const bool two_classes = enough_contrast(ws.otsu_, config);
  const ShadingField* field = nullptr;
  ws.shaded_ = false;
  if (config.method == Method::edge_fit) {
    if (levels == nullptr) {
      ws.shaded_ =
          ws.shading_.judge(ws.otsu_, two_classes, config.min_contrast_grey, config.min_separation);
      if (ws.shaded_) field = &ws.shading_;
    } else if (levels->shaded_) {
      field = &levels->shading_;
    }
  }
  if (!two_classes && field == nullptr) return DetectStatus::ok;
  if (levels == nullptr) x0 = y0 = 0;
  const FieldRows field_rows(field != nullptr ? *field : ws.shading_, x0, y0, image.width());
  const auto label = [&](Polarity p) {
    return field != nullptr ? label_blobs(image, field_rows, p, ws.labelling_)
                            : label_blobs(image, ws.otsu_.threshold, p, ws.labelling_);
  };

  DetectStatus status = DetectStatus::ok;
  Polarity polarity = config.polarity == Polarity::dark ? Polarity::dark : Polarity::bright;
  if (levels != nullptr) polarity = levels->polarity_used_;
  LabelStatus label_status = label(polarity);
  if (levels == nullptr && config.polarity == Polarity::automatic &&
      DetectorAccess::accepted(ws, config, /*count_only=*/true) == 0) {
    polarity = Polarity::dark;
    label_status = label(polarity);
  }
  ws.polarity_used_ = polarity;
  if (label_status == LabelStatus::too_many_blobs) status = DetectStatus::too_many_blobs;
  DetectorAccess::accepted(ws, config, /*count_only=*/false);

  const bool bright = polarity == Polarity::bright;
  const pass::Levels global{bright ? ws.otsu_.mean_below : ws.otsu_.mean_above,
                            bright ? ws.otsu_.mean_above : ws.otsu_.mean_below};
  const pass::Scratch scratch{ws.s_.data(),       ws.t_.data(),         ws.substrate_.data(),
                              ws.sums_.data(),    ws.outside_.data(),   ws.grey_.data(),
                              ws.scratch_.data(), ws.inlier_.data(),    ws.s_.size() / 4,
                              ws.d_.data(),       ws.residual_f_.data()};
  EdgeFitter fitter(image, config, global, bright, scratch, ws.windows_, field, x0, y0);
  const auto blobs = ws.labelling_.blobs();
  for (std::size_t i = 0; i < blobs.size(); ++i) {
    if (i >= ws.sizes_.size() || ws.sizes_[i] == 0) continue;
    if (ws.feature_count_ == ws.features_.size()) {
      status = DetectStatus::too_many_features;
      break;
    }
    const Box& box = blobs[i].box;
    Feature feature;
    feature.box = box;
    feature.width_px = box.width;
    feature.height_px = box.height;
    feature.first_point = static_cast<std::uint32_t>(ws.point_count_);
    std::array<EdgeLine, 4> lines{};
    if (config.method == Method::paper) {
      const PaperCentre paper = paper_centre(image, box);
      if (!paper.valid) {
        ++ws.failed_fits_;
        continue;
      }
      feature.centre_px = paper.centre_px;
      for (const Vec2& p : paper.points_px) {
        if (ws.point_count_ < ws.points_.size()) ws.points_[ws.point_count_++] = p;
      }
    } else {
      FeatureFit fit;
      if (!fitter.coarse(box, fit) || !fitter.measure(box, fit)) {
        ++ws.failed_fits_;
        continue;
      }
      lines = fit.lines;
      const auto c = EdgeFitter::corners_of(fit);
      feature.centre_px = 0.25 * (c[0] + c[1] + c[2] + c[3]);
      feature.width_px = 0.5 * (pass::length(c[1] - c[0]) + pass::length(c[3] - c[2]));
      feature.height_px = 0.5 * (pass::length(c[2] - c[0]) + pass::length(c[3] - c[1]));
      const double angle =
          0.25 * (std::atan(fit.lines[kTop].c1) + std::atan(fit.lines[kBottom].c1) -
                  std::atan(fit.lines[kLeft].c1) - std::atan(fit.lines[kRight].c1));
      feature.orientation_deg = angle * 180.0 / std::numbers::pi;
      double sum_sq = 0.0;
      for (const EdgeLine& line : fit.lines) sum_sq += line.rms_px * line.rms_px;
      feature.quality_px = std::sqrt(0.25 * sum_sq);
      if (!(feature.quality_px <= config.max_quality_px)) {
        ++ws.failed_fits_;
        continue;
      }
      feature.blur_px = fit.blur.sigma_px;
      for (int e = 0; e < 4; ++e) {
        const auto ue = static_cast<std::size_t>(e);
        const bool along_x = kEdges[ue].along_x;
        const std::size_t room = ws.points_.size() - ws.point_count_;
        const std::size_t count = std::min(static_cast<std::size_t>(fit.count[ue]), room);
        const double* __restrict s = fitter.s() + fit.first[ue];
        const double* __restrict t = fitter.t() + fit.first[ue];
        Vec2* __restrict out = ws.points_.data() + ws.point_count_;
        if (along_x) {
          for (std::size_t k = 0; k < count; ++k) out[k] = Vec2{s[k], t[k]};
        } else {
          for (std::size_t k = 0; k < count; ++k) out[k] = Vec2{t[k], s[k]};
        }
        ws.point_count_ += count;
      }
    }
    feature.point_count = static_cast<std::uint32_t>(ws.point_count_) - feature.first_point;
    ws.lines_[ws.feature_count_] = lines;
    ws.features_[ws.feature_count_++] = feature;
  }
  if (config.method == Method::edge_fit) drop_cut(image, config, ws);
  return status;
}

}  // namespace kiloservo::detect
