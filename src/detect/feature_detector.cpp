// SPDX-License-Identifier: MIT
#include "kiloservo/detect/feature_detector.hpp"
#include "kiloservo/io/config_schema.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>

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

Error validate(const DetectorConfig& c) {
  Error errors;
  const auto check = [&errors](const char* name, double value, double lo, double hi) {
    io::check_bounds(errors, std::string("detect: ") + name, value, io::Bounds{lo, hi});
  };
  check("histogram_row_step", c.histogram_row_step, 1, 16);
  check("min_contrast_grey", c.min_contrast_grey, 0, 255);
  check("min_area_px", c.min_area_px, 1, 1e9);
  check("min_size_px", c.min_size_px, 1, 1e6);
  check("min_fill", c.min_fill, 0, 1);
  check("size_tolerance", c.size_tolerance, 0, 10);
  check("expected_width_px", c.expected_width_px, 0, 1e6);
  check("expected_height_px", c.expected_height_px, 0, 1e6);
  check("edge_window_px", c.edge_window_px, 1, 8);
  check("corner_margin_px", c.corner_margin_px, 0, 32);
  check("max_features", c.max_features, 1, 1 << 20);
  check("max_edge_points", c.max_edge_points, 0, 1 << 26);
  return errors;
}

DetectorWorkspace::DetectorWorkspace(const DetectorConfig& config, int max_width, int max_height)
    : labelling_(max_width, max_height, std::max(4 * config.max_features, 4096)),
      features_(static_cast<std::size_t>(std::max(config.max_features, 1))),
      points_(static_cast<std::size_t>(std::max(config.max_edge_points, 0))),
      sizes_(static_cast<std::size_t>(std::max(4 * config.max_features, 4096))) {
  const auto n = static_cast<std::size_t>(std::max(max_width, max_height) + 1);
  for (auto* v : {&s_, &t_, &sums_, &outside_, &substrate_}) v->resize(4 * n);
  scratch_.resize(n);
  inlier_.resize(n);
  grey_.resize(7 * n);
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

PixelLine profile(ConstGrayView image, bool along_x, int s) noexcept {
  // An edge along x is crossed by column s; an edge along y by row s.
  if (along_x) return {image.data() + s, image.stride(), 0, image.height() - 1};
  return {image.row(s), 1, 0, image.width() - 1};
}

struct Levels {
  double substrate;
  double feature;
  bool brighter;  // feature brighter than substrate
};

// Linear regression sums of a level along an edge.
struct LevelFit {
  double n = 0, s = 0, ss = 0, v = 0, sv = 0;
  void add(double at, double value) noexcept {
    n += 1;
    s += at;
    ss += at * at;
    v += value;
    sv += at * value;
  }
  [[nodiscard]] double mean() const noexcept { return v / n; }
  // The level along the edge: linear when the samples span enough of it, else their mean.
  struct Line {
    double mean_s;
    double mean_v;
    double slope;
    [[nodiscard]] double at(double where) const noexcept {
      return mean_v + slope * (where - mean_s);
    }
  };
  [[nodiscard]] Line line(bool linear) const noexcept {
    const double ms = s / n;
    const double var = ss / n - ms * ms;
    if (!linear || n < 8 || var < 4.0) return {ms, mean(), 0.0};
    return {ms, mean(), (sv / n - ms * mean()) / var};
  }
};

// The same sums in integers (positions and grey levels are integers), exact in any order.
struct LevelSums {
  std::int64_t n = 0, s = 0, ss = 0, v = 0, sv = 0;
  void add(int at, double value) noexcept { add_pair_of(1, at, static_cast<int>(value)); }
  void add_pair(int at, int value_sum) noexcept { add_pair_of(2, at, value_sum); }
  void add_pair_of(int count, int at, int value_sum) noexcept {
    const std::int64_t a = at;
    n += count;
    s += count * a;
    ss += count * a * a;
    v += value_sum;
    sv += a * value_sum;
  }
  [[nodiscard]] LevelFit fit() const noexcept {
    return {static_cast<double>(n), static_cast<double>(s), static_cast<double>(ss),
            static_cast<double>(v), static_cast<double>(sv)};
  }
};

struct FeatureFit {
  std::array<EdgeLine, 4> lines;
  std::array<int, 4> first{};  // index range of each edge's points in the scratch arrays
  std::array<int, 4> count{};
};

class EdgeFitter {
 public:
  EdgeFitter(ConstGrayView image, const DetectorConfig& config, const Levels& global,
             DetectorWorkspace& ws, std::vector<double>& s, std::vector<double>& t,
             std::vector<double>& sums, std::vector<double>& outside,
             std::vector<double>& substrate, std::vector<double>& scratch,
             std::vector<std::uint8_t>& inlier, std::vector<std::int32_t>& grey) noexcept
      : image_(image),
        config_(config),
        global_(global),
        s_(s),
        t_(t),
        sums_(sums),
        outside_(outside),
        substrate_(substrate),
        scratch_(scratch),
        inlier_(inlier),
        grey_(grey) {
    (void)ws;
  }

  // Coarse lines from the level crossings on the central half of each edge.
  bool coarse(const Box& box, FeatureFit& fit) noexcept {
    const double level = 0.5 * (global_.substrate + global_.feature);
    const std::size_t stride = s_.size() / 4;
    for (int e = 0; e < 4; ++e) {
      const EdgeSide side = kEdges[static_cast<std::size_t>(e)];
      const int length = side.along_x ? box.width : box.height;
      const int origin = side.along_x ? box.x : box.y;
      const int near = side.along_x ? box.y : box.x;
      const int extent = side.along_x ? box.height : box.width;
      const int from = side.feature_after ? near - 2 : near + extent + 1;
      const int to = near + extent / 2;
      const int dir = side.feature_after ? 1 : -1;
      double* s = s_.data() + stride * static_cast<std::size_t>(e);
      double* t = t_.data() + stride * static_cast<std::size_t>(e);
      std::size_t n = 0;
      const int step = std::max(length / 16, 1);
      for (int k = origin + length / 4; k <= origin + (3 * length) / 4; k += step) {
        const double c = level_crossing(profile(image_, side.along_x, k), from, to, dir, level,
                                        global_.brighter);
        if (std::isnan(c)) continue;
        s[n] = k;
        t[n++] = c;
      }
      if (n < 2) return false;
      fit.lines[static_cast<std::size_t>(e)] =
          fit_edge_line({s, n}, {t, n}, {inlier_.data(), n}, {scratch_.data(), n});
      if (!fit.lines[static_cast<std::size_t>(e)].valid()) return false;
    }
    return true;
  }

  // One refinement: area edge points along the straight length of each edge, robust lines.
  bool refine(FeatureFit& fit, int step) noexcept {
    const std::array<Vec2, 4> corners = corners_of(fit);  // TL, TR, BL, BR
    const double h = config_.edge_window_px;
    const double m = config_.corner_margin_px;
    const std::size_t stride = s_.size() / 4;
    std::array<LevelSums, 4> substrate_sums{};
    std::array<LevelSums, 4> feature_sums{};
    std::array<std::size_t, 4> counts{};
    for (int e = 0; e < 4; ++e) {
      const auto ue = static_cast<std::size_t>(e);
      const EdgeSide side = kEdges[ue];
      double lo_end, hi_end;
      switch (e) {
        case kTop:
          lo_end = corners[0].x;
          hi_end = corners[1].x;
          break;
        case kBottom:
          lo_end = corners[2].x;
          hi_end = corners[3].x;
          break;
        case kLeft:
          lo_end = corners[0].y;
          hi_end = corners[2].y;
          break;
        default:
          lo_end = corners[1].y;
          hi_end = corners[3].y;
          break;
      }
      const int limit = (side.along_x ? image_.width() : image_.height()) - 1;
      const int s_lo = std::max(static_cast<int>(std::ceil(lo_end + m)), 0);
      const int s_hi = std::min(static_cast<int>(std::floor(hi_end - m)), limit);
      const int away = side.feature_after ? -1 : 1;  // towards the substrate along t
      std::size_t n = 0;
      double* s = s_.data() + stride * ue;
      double* t = t_.data() + stride * ue;
      double* sums = sums_.data() + stride * ue;
      double* outside = outside_.data() + stride * ue;
      double* half = substrate_.data() + stride * ue;
      LevelSums& sub_sums = substrate_sums[ue];
      LevelSums& fea_sums = feature_sums[ue];
      if (inner_edge(fit.lines[ue], side.along_x, s_lo, s_hi, step, side.feature_after, s, t, half,
                     sums, outside, n, sub_sums, fea_sums)) {
        counts[ue] = n;
        continue;
      }
      for (int k = s_lo; k <= s_hi && n < stride; k += step) {
        const PixelLine line = profile(image_, side.along_x, k);
        const double t0 = fit.lines[ue].at(k);
        // Near the image border the window shrinks symmetrically: the blur tails it cuts off
        // then cancel, where filling the missing pixels with the substrate level would not.
        const double hk = std::min({h, t0 + 0.5, line.last + 0.5 - t0});
        if (hk < 0.5) continue;
        const double lo = t0 - hk;
        const double hi = t0 + hk;
        const int u0 = floor_int(lo + 0.5);
        const int u1 = floor_int(hi + 0.5);
        // Levels from the two pixels just beyond the window on each side.
        const int ub = floor_int(t0 + away * (h + 1.0) + 0.5);
        const int uf = floor_int(t0 - away * (h + 1.0) + 0.5);
        const int before = side.feature_after ? ub : uf;  // u0 - 1 but for rounding
        const int after = side.feature_after ? uf : ub;   // u1 + 1
        if (hk == h && u1 > u0 && before == u0 - 1 && after == u1 + 1 && u0 - 2 >= line.first &&
            u1 + 2 <= line.last) {
          // The whole window and its level pixels inside the image: the same sums as
          // window_sum() and the level loop below, without their per-pixel checks.
          const std::uint8_t* p = line.origin + static_cast<std::ptrdiff_t>(u0) * line.step;
          const double w0 = u0 + 0.5 - lo;
          const double w1 = hi - (u1 - 0.5);
          double inside = w0 > 0.0 ? w0 * p[0] : 0.0;
          int whole = 0;
          for (int u = 1; u < u1 - u0; ++u) whole += p[u * line.step];
          inside += whole;
          if (w1 > 0.0) inside += w1 * p[(u1 - u0) * line.step];
          const int low_pair = p[-line.step] + p[-2 * line.step];
          const int high_pair = p[(u1 - u0 + 1) * line.step] + p[(u1 - u0 + 2) * line.step];
          s[n] = k;
          t[n] = t0;
          half[n] = hk;
          sums[n] = inside;
          outside[n] = 0.0;
          ++n;
          sub_sums.add_pair(k, side.feature_after ? low_pair : high_pair);
          fea_sums.add_pair(k, side.feature_after ? high_pair : low_pair);
          continue;
        }
        const WindowSum sum = window_sum(line, lo, hi);
        s[n] = k;
        t[n] = t0;
        half[n] = hk;
        sums[n] = sum.inside;
        outside[n] = sum.outside_length;
        ++n;
        for (int j = 0; j < 2; ++j) {
          if (line.inside(ub + away * j)) sub_sums.add(k, line.at(ub + away * j));
          if (line.inside(uf - away * j)) fea_sums.add(k, line.at(uf - away * j));
        }
      }
      counts[ue] = n;
    }
    std::array<LevelFit, 4> substrate_fit{};
    std::array<LevelFit, 4> feature_fit{};
    for (std::size_t e = 0; e < 4; ++e) {
      substrate_fit[e] = substrate_sums[e].fit();
      feature_fit[e] = feature_sums[e].fit();
    }
    for (int e = 0; e < 4; ++e) {
      const auto ue = static_cast<std::size_t>(e);
      const EdgeSide side = kEdges[ue];
      const std::size_t n = counts[ue];
      if (n < 3) return false;
      // An edge without its own samples (at the image border) borrows the perpendicular pair's.
      const LevelFit* sub = &substrate_fit[ue];
      const LevelFit* fea = &feature_fit[ue];
      const std::size_t other = side.along_x ? 2 : 0;
      if (sub->n < 2)
        sub = substrate_fit[other].n >= substrate_fit[other + 1].n ? &substrate_fit[other]
                                                                   : &substrate_fit[other + 1];
      if (fea->n < 2)
        fea = feature_fit[other].n >= feature_fit[other + 1].n ? &feature_fit[other]
                                                               : &feature_fit[other + 1];
      const bool own_sub = sub == &substrate_fit[ue];
      const bool own_fea = fea == &feature_fit[ue];
      double* s = s_.data() + stride * ue;
      double* t = t_.data() + stride * ue;
      const double* sums = sums_.data() + stride * ue;
      const double* outside = outside_.data() + stride * ue;
      const double* half = substrate_.data() + stride * ue;
      const LevelFit::Line sub_line =
          sub->n >= 1 ? sub->line(own_sub) : LevelFit::Line{0.0, global_.substrate, 0.0};
      const LevelFit::Line fea_line =
          fea->n >= 1 ? fea->line(own_fea) : LevelFit::Line{0.0, global_.feature, 0.0};
      // area_edge_position() for every point (the same operations in the same order). The level
      // lines are linear in s: when their gap is wide and of one sign at both ends, no point
      // falls back to the global levels, and the loop has no branch (it vectorises).
      const double gap_first = fea_line.at(s[0]) - sub_line.at(s[0]);
      const double gap_last = fea_line.at(s[n - 1]) - sub_line.at(s[n - 1]);
      const bool wide =
          (gap_first >= 2.0 && gap_last >= 2.0) || (gap_first <= -2.0 && gap_last <= -2.0);
      if (wide) {
        const double sign = side.feature_after ? -1.0 : 1.0;
        for (std::size_t i = 0; i < n; ++i) {
          const double b = sub_line.at(s[i]);
          const double f = fea_line.at(s[i]);
          const double lo = t[i] - half[i];
          const double hi = t[i] + half[i];
          const double contrast = f - b;
          const double midpoint = 0.5 * (b + f);
          const double excess = sums[i] + b * outside[i] - midpoint * (hi - lo);
          const double centre = 0.5 * (lo + hi);
          t[i] = centre + sign * (excess / contrast);
        }
      } else {
        for (std::size_t i = 0; i < n; ++i) {
          double b = sub_line.at(s[i]);
          double f = fea_line.at(s[i]);
          if (std::abs(f - b) < 1.0) {
            b = global_.substrate;
            f = global_.feature;
          }
          const double lo = t[i] - half[i];
          const double hi = t[i] + half[i];
          const WindowSum sum{sums[i], 0.0, outside[i]};
          t[i] = area_edge_position(sum, lo, hi, b, f, side.feature_after);
        }
      }
      fit.first[ue] = static_cast<int>(stride * ue);
      fit.count[ue] = static_cast<int>(n);
      fit.lines[ue] = fit_edge_line({s, n}, {t, n}, {inlier_.data(), n}, {scratch_.data(), n});
      if (fit.lines[ue].inliers < 3) return false;
    }
    return true;
  }

  // The edge points of an edge whose windows and level pixels all lie inside the image, with the
  // sums of the general per-profile path below (integers, exact in any order) but none of its
  // per-pixel checks. A top or bottom edge is taken a run of constant window rows at a time,
  // row by row, so the sums run over contiguous memory (and vectorise in the dense pass); a left
  // or right edge's profiles are rows already. False if the edge does not qualify.
  bool inner_edge(const EdgeLine& line, bool along_x, int s_lo, int s_hi, int step,
                  bool feature_after, double* __restrict s, double* __restrict t,
                  double* __restrict half, double* __restrict sums, double* __restrict outside,
                  std::size_t& n, LevelSums& sub_sums, LevelSums& fea_sums) noexcept {
    const double h = config_.edge_window_px;
    const std::size_t stride = s_.size() / 4;
    if (s_hi < s_lo) return false;
    const int count = (s_hi - s_lo) / step + 1;
    if (static_cast<std::size_t>(count) > stride) return false;
    const double t_first = line.at(s_lo);
    const double t_last = line.at(s_lo + (count - 1) * step);
    const double t_min = std::min(t_first, t_last);
    const double t_max = std::max(t_first, t_last);
    const int extent = along_x ? image_.height() : image_.width();
    // Pixels u0 - 2 .. u1 + 2 inside the image, with a margin against rounding at the ends.
    if (!(t_min - h >= 1.5 + 1e-6) || !(t_max + h <= extent - 2.5 - 1e-6)) return false;
    std::int32_t* __restrict first = grey_.data();
    std::int32_t* __restrict whole = first + stride;
    std::int32_t* __restrict final = first + 2 * stride;
    std::int32_t* __restrict low = first + 3 * stride;
    std::int32_t* __restrict high = first + 4 * stride;
    std::int32_t* __restrict start = first + 5 * stride;  // u0: the window's first pixel
    std::int32_t* __restrict end = first + 6 * stride;    // u1: its last
    const double c0 = line.c0;
    const double c1 = line.c1;
    const double s_ref = line.s_ref;
    for (int i = 0; i < count; ++i) {
      const double k = s_lo + i * step;
      const double tk = c0 + c1 * (k - s_ref);  // line.at(k)
      s[i] = k;
      t[i] = tk;
      half[i] = h;
      outside[i] = 0.0;
      // floor_int() of positive values (checked above): truncation.
      start[i] = static_cast<std::int32_t>(tk - h + 0.5);
      end[i] = static_cast<std::int32_t>(tk + h + 0.5);
    }
    const std::ptrdiff_t across = along_x ? image_.stride() : 1;  // from pixel u to u + 1
    const std::ptrdiff_t along = along_x ? step : step * image_.stride();
    const std::uint8_t* origin = along_x ? image_.data() + s_lo : image_.row(s_lo);
    if (along_x && step == 1) {
      // A run of columns with the same window rows at a time, row by row.
      for (int i = 0; i < count;) {
        const int u0 = start[i];
        const int u1 = end[i];
        // The window ends are monotonic in k (the line is; rounding keeps the order), so equal
        // ends at both extremes mean one run: the usual axis-aligned edge.
        int j = i + 1;
        if (start[count - 1] == u0 && end[count - 1] == u1) {
          j = count;
        } else {
          while (j < count && start[j] == u0 && end[j] == u1) ++j;
        }
        const int length = j - i;
        const auto row = [&](int u) { return origin + u * across + i; };
        const std::uint8_t* __restrict r0 = row(u0);
        const std::uint8_t* __restrict r1 = row(u1);
        const std::uint8_t* __restrict b1 = row(u0 - 1);
        const std::uint8_t* __restrict b2 = row(u0 - 2);
        const std::uint8_t* __restrict a1 = row(u1 + 1);
        const std::uint8_t* __restrict a2 = row(u1 + 2);
        for (int q = 0; q < length; ++q) {
          first[i + q] = r0[q];
          final[i + q] = r1[q];
          low[i + q] = b1[q] + b2[q];
          high[i + q] = a1[q] + a2[q];
          whole[i + q] = 0;
        }
        for (int u = u0 + 1; u < u1; ++u) {
          const std::uint8_t* __restrict r = row(u);
          for (int q = 0; q < length; ++q) whole[i + q] += r[q];
        }
        i = j;
      }
    } else {
      // Profile by profile; the common window of four steps (5 pixels) written out.
      for (int i = 0; i < count; ++i) {
        const int u0 = start[i];
        const int width = end[i] - u0;
        const std::uint8_t* p = origin + i * along + u0 * across;
        first[i] = p[0];
        final[i] = p[width * across];
        low[i] = p[-across] + p[-2 * across];
        high[i] = p[(width + 1) * across] + p[(width + 2) * across];
        int w = 0;
        if (width == 4) {
          w = p[across] + p[2 * across] + p[3 * across];
        } else {
          for (int u = 1; u < width; ++u) w += p[u * across];
        }
        whole[i] = w;
      }
    }
    for (int q = 0; q < count; ++q) {
      const double lo = t[q] - h;
      const double hi = t[q] + h;
      // w0 > 0 always (u0 = floor(lo + ½)); w1 >= 0 but for rounding, where the general path
      // skips the pixel: a zero weight adds nothing either.
      const double w0 = start[q] + 0.5 - lo;
      const double w1 = hi - (end[q] - 0.5);
      const double w1_used = w1 > 0.0 ? w1 : 0.0;
      double inside = w0 * first[q];
      inside += whole[q];
      inside += w1_used * final[q];
      sums[q] = inside;
    }
    // Level sums: Σk and Σk² in closed form; the grey sums in integers (exact), relative to the
    // first profile so that 32 bits hold them.
    const std::int64_t c = count;
    const std::int64_t a = s_lo;
    const std::int64_t d = step;
    const std::int64_t sum_i = c * (c - 1) / 2;
    const std::int64_t sum_ii = (c - 1) * c * (2 * c - 1) / 6;
    const std::int64_t ks = c * a + d * sum_i;
    const std::int64_t kss = c * a * a + 2 * a * d * sum_i + d * d * sum_ii;
    std::int64_t low_sum = 0, low_moment = 0, high_sum = 0, high_moment = 0;
    constexpr int kBlock = 2048;  // 510 · Σi over a block stays below 2^31
    for (int b = 0; b < count; b += kBlock) {
      const int stop = std::min(count, b + kBlock);
      std::int32_t ls = 0, lm = 0, hs = 0, hm = 0;
      for (int i = b; i < stop; ++i) {
        const std::int32_t r = i - b;
        ls += low[i];
        lm += r * low[i];
        hs += high[i];
        hm += r * high[i];
      }
      const std::int64_t k0 = a + d * b;  // k = k0 + d·r
      low_sum += ls;
      high_sum += hs;
      low_moment += k0 * ls + d * lm;
      high_moment += k0 * hs + d * hm;
    }
    // Two level pixels per profile on each side.
    const LevelSums low_sums{2 * c, 2 * ks, 2 * kss, low_sum, low_moment};
    const LevelSums high_sums{2 * c, 2 * ks, 2 * kss, high_sum, high_moment};
    // Feature on the +t side: the substrate lies before the window.
    sub_sums = feature_after ? low_sums : high_sums;
    fea_sums = feature_after ? high_sums : low_sums;
    n = static_cast<std::size_t>(count);
    return true;
  }

  static std::array<Vec2, 4> corners_of(const FeatureFit& fit) noexcept {
    return {intersect(fit.lines[kTop], fit.lines[kLeft]),
            intersect(fit.lines[kTop], fit.lines[kRight]),
            intersect(fit.lines[kBottom], fit.lines[kLeft]),
            intersect(fit.lines[kBottom], fit.lines[kRight])};
  }

  [[nodiscard]] const std::vector<double>& s() const noexcept { return s_; }
  [[nodiscard]] const std::vector<double>& t() const noexcept { return t_; }

 private:
  ConstGrayView image_;
  const DetectorConfig& config_;
  Levels global_;
  std::vector<double>& s_;
  std::vector<double>& t_;
  std::vector<double>& sums_;
  std::vector<double>& outside_;
  std::vector<double>& substrate_;
  std::vector<double>& scratch_;
  std::vector<std::uint8_t>& inlier_;
  std::vector<std::int32_t>& grey_;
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
  // Gates the last labelling; returns the number of accepted blobs, marking them in sizes_.
  static int accepted(DetectorWorkspace& ws, const DetectorConfig& c, bool count_only) noexcept {
    const auto blobs = ws.labelling_.blobs();
    const auto candidate = [&c](const Blob& b) {
      if (b.touches_border) return false;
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
    if (n == 0) return 0;
    const int expected_w =
        c.expected_width_px > 0 ? c.expected_width_px : median({ws.sizes_.data(), n});
    const int expected_h =
        c.expected_height_px > 0 ? c.expected_height_px : median({ws.sizes_.data() + half, n});
    int accepted = 0;
    int incomplete = 0;
    int rejected = 0;
    std::size_t k = 0;
    for (const Blob& b : blobs) {
      bool ok = candidate(b) && within(b.box.width, expected_w, c.size_tolerance) &&
                within(b.box.height, expected_h, c.size_tolerance);
      if (b.touches_border) {
        ++incomplete;
      } else if (!ok && b.area_px >= c.min_area_px) {
        ++rejected;
      }
      if (!count_only && k < ws.sizes_.size()) ws.sizes_[k] = ok ? 1 : 0;
      ++k;
      accepted += ok ? 1 : 0;
    }
    if (!count_only) {
      ws.rejected_incomplete_ = incomplete;
      ws.rejected_size_ = rejected;
    }
    return accepted;
  }
};

DetectStatus detect(ConstGrayView image, const DetectorConfig& config,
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
  compute_histogram(image, config.histogram_row_step, ws.histogram_);
  ws.saturated_px_ = static_cast<int>(ws.histogram_[255]) * config.histogram_row_step;
  ws.otsu_ = otsu_threshold(ws.histogram_);
  if (ws.otsu_.mean_above - ws.otsu_.mean_below < config.min_contrast_grey) return DetectStatus::ok;

  DetectStatus status = DetectStatus::ok;
  Polarity polarity = config.polarity == Polarity::dark ? Polarity::dark : Polarity::bright;
  LabelStatus label_status = label_blobs(image, ws.otsu_.threshold, polarity, ws.labelling_);
  if (config.polarity == Polarity::automatic &&
      DetectorAccess::accepted(ws, config, /*count_only=*/true) == 0) {
    polarity = Polarity::dark;
    label_status = label_blobs(image, ws.otsu_.threshold, polarity, ws.labelling_);
  }
  ws.polarity_used_ = polarity;
  if (label_status == LabelStatus::too_many_blobs) status = DetectStatus::too_many_blobs;
  DetectorAccess::accepted(ws, config, /*count_only=*/false);

  const bool bright = polarity == Polarity::bright;
  const Levels global{bright ? ws.otsu_.mean_below : ws.otsu_.mean_above,
                      bright ? ws.otsu_.mean_above : ws.otsu_.mean_below, bright};
  EdgeFitter fitter(image, config, global, ws, ws.s_, ws.t_, ws.sums_, ws.outside_, ws.substrate_,
                    ws.scratch_, ws.inlier_, ws.grey_);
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
      // A sparse pass re-centres the windows on the edges; the dense pass measures them.
      if (!fitter.coarse(box, fit) || !fitter.refine(fit, 3) || !fitter.refine(fit, 1)) {
        ++ws.failed_fits_;
        continue;
      }
      const auto c = EdgeFitter::corners_of(fit);
      feature.centre_px = 0.25 * (c[0] + c[1] + c[2] + c[3]);
      feature.width_px = 0.5 * (norm(c[1] - c[0]) + norm(c[3] - c[2]));
      feature.height_px = 0.5 * (norm(c[2] - c[0]) + norm(c[3] - c[1]));
      const double angle =
          0.25 * (std::atan(fit.lines[kTop].c1) + std::atan(fit.lines[kBottom].c1) -
                  std::atan(fit.lines[kLeft].c1) - std::atan(fit.lines[kRight].c1));
      feature.orientation_deg = angle * 180.0 / std::numbers::pi;
      double sum_sq = 0.0;
      for (const EdgeLine& line : fit.lines) sum_sq += line.rms_px * line.rms_px;
      feature.quality_px = std::sqrt(0.25 * sum_sq);
      for (int e = 0; e < 4; ++e) {
        const auto ue = static_cast<std::size_t>(e);
        const bool along_x = kEdges[ue].along_x;
        const std::size_t room = ws.points_.size() - ws.point_count_;
        const std::size_t count = std::min(static_cast<std::size_t>(fit.count[ue]), room);
        const double* __restrict s = fitter.s().data() + fit.first[ue];
        const double* __restrict t = fitter.t().data() + fit.first[ue];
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
    ws.features_[ws.feature_count_++] = feature;
  }
  return status;
}

}  // namespace kiloservo::detect
