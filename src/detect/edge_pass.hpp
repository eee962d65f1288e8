// SPDX-License-Identifier: MIT
// One pass of area edge points over the four edges of a feature, and a robust line per edge: the
// per-frame core of edge-fit (feature_detector.cpp) and of tracking (tracking_detector.cpp).
//
// For each edge, the windows [t - h, t + h] are centred on the given line t(s) along the straight
// length between the corners (corner margin excluded), every `step` px; the substrate and feature
// levels come from the 2 px just beyond each end of the window, [t - h - 2, t - h] and
// [t + h, t + h + 2] (the window's end pixels' remaining parts included), fitted as lines along
// the edge (vignetting); each profile gives the area edge position (subpixel_edge.hpp) and
// fit_edge_line() the new line. An edge without level samples of its own (at the image border),
// or with a neighbouring feature so close that its blur reaches the substrate's level region,
// takes its substrate level from the feature's edges that are clear (borrowed_substrate()).
//
// A feature with no edge clear (a dense pattern, gaps of a few px on every side) has no clear
// substrate to borrow. Its gaps are then measured whole (Gap, gap_positions()): the light missing
// across a gap, from the feature's level to the neighbour's, has a sum and a first moment that
// give the gap's width and middle exactly for any symmetric blur, the substrate level aside,
// and the gap's deepest level is the substrate for the feature's other edges. A pair of edges
// whose gaps are narrower than h + 2 px takes its positions from the gaps' middles; the others
// keep the area positions with that substrate (detect_accuracy, when this was introduced:
// "gaps 4.0 × 5.3 px" RMS 0.0367 → 0.0067 px, max 0.148 → 0.033 px; "small 8×8 px", whose 6 px
// gaps are crowded too, RMS 0.0170 → 0.0154 px).
//
// The level regions are at the same distance from t on both sides, wherever t falls on the pixel
// grid. Whole pixels just beyond the window would not be: their distances from t differ by up to
// a pixel with t's phase, and with a blur's tails reaching them the levels' midpoint moved with
// it, the same way on a feature's top and bottom edges, whose phases nearly agree
// (detect_accuracy, blur σ 1.5 px, when this was introduced: RMS 0.0298 px that way, 0.0125 px
// this way).
//
// Shading across an edge: the level lines follow the shading along each edge, but a window's sum
// is taken against levels constant across it on each side. Where a factor V (vignetting) slopes
// across the edge, the sum falls short of that model's by (g₊ - g₋)·S, g the levels' slopes
// across and S from the window, the level regions and the blur (pixel_locking.hpp), and the
// edge moves by that over the contrast: inward on the dim side. d ln V / dt comes from the levels
// of the two parallel edges (shading_slopes()), and both levels are lowered by Δ/(2h) before the
// positions (detect_accuracy, when this was introduced: "vignetting 30 %" RMS 0.0101 → 0.0083 px,
// "vignetting 60 %" 0.0169 → 0.0095 px; every unshaded scene unchanged to the fourth decimal but
// "noise σ 8", 0.0240 → 0.0241 px). The same slopes carry a substrate level that an edge borrows
// from the perpendicular ones (borrowed_substrate()) to where it is used ("vignetting 60 %" RMS
// 0.0095 → 0.0086 px, largest error 0.072 → 0.036 px).
//
// Pixel locking: the end pixels of a window and of its level regions, taken as uniform, make the
// position err with the window's sub-pixel phase (pixel_locking.hpp). Where the model holds (2h
// whole, every window and level pixel inside the image, both levels the edge's own), each
// profile's position has K(σ)·g(w) taken off before the fit, σ the feature's blur (Blur),
// measured by the first pass over it on the edges clear of neighbours (measure_blur(); where
// none is, on every edge inside the image), which also sets the window the caller runs the next
// passes with (edge_window.hpp).
//
// Speed: an edge whose windows and level pixels all lie inside the image takes the inner path,
// with the sums of the general path but none of its per-pixel checks. A top or bottom edge is
// read a row at a time, 16 columns per SSE2 vector where the target has it; the windows' grey
// levels are summed in integers (exact in any order), and the positions are computed two lanes at
// a time together with the first least-squares sums of the line fit.
//
// Real-time contract: noexcept, no allocation (the scratch is the caller's).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "kiloservo/core/image.hpp"
#include "kiloservo/core/vec2.hpp"
#include "kiloservo/detect/edge_fit.hpp"
#include "kiloservo/detect/pixel_locking.hpp"
#include "kiloservo/detect/subpixel_edge.hpp"

namespace kiloservo::detect::pass {

enum { kTop = 0, kBottom = 1, kLeft = 2, kRight = 3 };
constexpr bool kAlongX[4] = {true, true, false, false};
constexpr bool kFeatureAfter[4] = {true, false, true, false};  // feature on the +t side

inline PixelLine profile(ConstGrayView image, bool along_x, int s) noexcept {
  // An edge along x is crossed by column s; an edge along y by row s.
  if (along_x) return {image.data() + s, image.stride(), 0, image.height() - 1};
  return {image.row(s), 1, 0, image.width() - 1};
}

// |v| of the moderate vectors between corners, without hypot()'s care for overflow.
inline double length(Vec2 v) noexcept { return std::sqrt(dot(v, v)); }

inline std::array<Vec2, 4> corners_of(const EdgeLine* l) noexcept {  // TL, TR, BL, BR
  return {intersect(l[kTop], l[kLeft]), intersect(l[kTop], l[kRight]),
          intersect(l[kBottom], l[kLeft]), intersect(l[kBottom], l[kRight])};
}

// The level samples of an edge's profiles i on its two sides: Σ v and Σ i·v, each v the grey sum
// of a 2 px level region, as the pair of whole pixels two and one beyond a window end pixel
// (integers: exact in any order) plus the region's fractional part (region_part()).
struct SideSums {
  std::int64_t low = 0, low_moment = 0, high = 0, high_moment = 0;
  double low_part = 0.0, low_part_moment = 0.0, high_part = 0.0, high_part_moment = 0.0;
  void add_pairs(int i, int low_pair, int high_pair) noexcept {
    low += low_pair;
    low_moment += static_cast<std::int64_t>(i) * low_pair;
    high += high_pair;
    high_moment += static_cast<std::int64_t>(i) * high_pair;
  }
  void add_parts(int i, double low_v, double high_v) noexcept {
    low_part += low_v;
    low_part_moment += i * low_v;
    high_part += high_v;
    high_part_moment += i * high_v;
  }
};

// The fractional part of the level region beyond a window end pixel `end` of weight `w` in the
// window, `far` the pixel two beyond it: the region [end of window, + 2 px] takes the end pixel's
// remaining 1 - w, the next pixel whole and w of `far`, i.e. the pair (next + far) plus this.
inline double region_part(double end, double far, double w) noexcept {
  return (1.0 - w) * (end - far);
}

// Linear regression sums of a grey level along an edge (positions in integers).
struct LevelSums {
  std::int64_t n = 0, s = 0, ss = 0;
  double v = 0.0, sv = 0.0;
  void add_pair_of(int count, int at, double value_sum) noexcept {
    const std::int64_t a = at;
    n += count;
    s += count * a;
    ss += count * a * a;
    v += value_sum;
    sv += static_cast<double>(a) * value_sum;
  }
  // The level along the edge: linear when the samples span enough of it (their variance in s at
  // least `min_var`), else their mean.
  struct Line {
    double mean_s;
    double mean_v;
    double slope;
    [[nodiscard]] double at(double where) const noexcept {
      return mean_v + slope * (where - mean_s);
    }
  };
  [[nodiscard]] Line line(bool linear, double min_var) const noexcept {
    const double dn = static_cast<double>(n);
    const double ms = static_cast<double>(s) / dn;
    const double mv = v / dn;
    const double var = static_cast<double>(ss) / dn - ms * ms;
    if (!linear || n < 8 || var < min_var) return {ms, mv, 0.0};
    return {ms, mv, (sv / dn - ms * mv) / var};
  }
};

// An edge's two level lines for its positions, and the samples behind each where they are the
// edge's own (else 0: borrowed, or the fallback's).
struct EdgeLevels {
  LevelSums::Line substrate{0.0, 0.0, 0.0}, feature{0.0, 0.0, 0.0};
  std::int64_t substrate_samples = 0, feature_samples = 0;
};

// What lies beyond an edge's substrate level region (EdgePass::neighbour_beyond()): clear, a
// neighbour close (its blur reaches the region), or unknown (the image border); unmeasured
// before a pass measures it.
enum class Neighbour : std::uint8_t { unmeasured, clear, close, unknown };

// A feature's Neighbour per edge, kept by the caller between passes over the same feature and
// between frames by a track: a pass measures the unmeasured edges only. A gap of a rigid pattern
// stays what it was; a track makes its unknown edges unmeasured again each frame (a feature
// moving in from the image border can tell once it is far enough inside).
struct Crowding {
  std::array<Neighbour, 4> edge{};
};

// A feature's blur σ in px (pixel_locking.hpp), kept like Crowding: NaN until a pass measures it
// (on edges clear of neighbours and of the image border; it stays NaN where none is).
struct Blur {
  double sigma_px = std::numeric_limits<double>::quiet_NaN();
};

// The gap beyond an edge, from the mean of its profiles (EdgePass::measure_gap()): the light
// missing across it, from the feature's level to the neighbour's, has a sum and a first moment
// exact for any symmetric blur whatever the substrate level; in units of the contrast down to
// the deepest level (a few per cent short in a narrow gap: widths err by that share of the gap,
// a centre only by that share of the difference between the gaps on its two sides).
struct Gap {
  double deepest_level = 0.0;  // the mean profile's deepest grey: near the substrate's
  double contrast = 0.0;       // the feature's level less the deepest (signed)
  double far_level = 0.0;      // the neighbour's level, at the range's end
  int last = 0;                // the range: pixels -(ceil(h) + 1) .. last beyond the edge
  double width_px = 0.0;       // the mean profile's missing light: the gap's width
};

// Global levels, used where the local ones are too close to tell the sides apart.
struct Levels {
  double substrate;
  double feature;
};

// Scratch for one pass: `stride` entries per edge in each of the double arrays, `13 * stride`
// integers, `stride` residuals and inlier flags.
struct Scratch {
  double* s;
  double* t;
  double* half;
  double* sums;
  double* outside;
  std::int32_t* grey;
  double* residual;
  std::uint8_t* inlier;
  std::size_t stride;
  float* d = nullptr;           // 4 · stride: the fast path's positions relative to the windows
  float* residual_f = nullptr;  // stride
};

class EdgePass {
 public:
  // `locking`: the model that corrects the positions (nullptr, or one for another window: none).
  EdgePass(ConstGrayView image, double window_px, double corner_margin_px, const Scratch& scratch,
           const PixelLocking* locking = nullptr) noexcept
      : image_(image),
        h_(window_px),
        m_(corner_margin_px),
        w_(scratch),
        locking_(locking != nullptr && locking->applies() && locking->window_px() == window_px
                     ? locking
                     : nullptr),
        sharp_shading_(PixelLocking::model_shading(0.0, window_px)) {}

  // `lines` in (the windows' centres), refitted lines out; `first`/`count` give each edge's
  // points in the scratch arrays (s, t). `fallback`: the levels for a profile whose local levels
  // differ by less than 1 grey (nullptr: the pass fails instead).
  // `keep_points`: leave every edge's points (s, t) in the scratch (else only the lines count).
  // `crowding` and `blur`: the feature's, measured here unless known.
  bool run(EdgeLine* lines, int step, const Levels* fallback, std::array<int, 4>& first,
           std::array<int, 4>& count, Crowding& crowding, Blur& blur,
           bool keep_points = true) noexcept;

  [[nodiscard]] double window_px() const noexcept { return h_; }

  // Whether the last run() measured an edge profile by profile (windows or level pixels beyond
  // the image border): there the shrunk windows make the positions depend on the input line.
  [[nodiscard]] bool bordered() const noexcept { return bordered_; }

 private:
  // The fast path: a top or bottom edge, every column, windows of a whole number m of pixels and
  // every window and level pixel inside the image. Its window runs (columns with the same rows)
  // are found by bisection on the monotonic window start; its level regions are summed 16 columns
  // at a time; then each column's position relative to its window centre, d = t' - t, comes
  // from 16-bit pixel sums in 4-lane floats (|d| is a few px: float keeps it to ~1e-6 px), and
  // the robust line is fitted to d (robust_fit(), the rules of fit_edge_line()) and added to the
  // window line.
  [[nodiscard]] int window_start(const EdgeLine& line, int k) const noexcept {
    const double tk = line.c0 + line.c1 * (static_cast<double>(k) - line.s_ref);
    return static_cast<int>(tk - h_ + 0.5);  // as inner_edge(): positive, so truncation
  }
  [[nodiscard]] int window_end(const EdgeLine& line, int k) const noexcept {
    const double tk = line.c0 + line.c1 * (static_cast<double>(k) - line.s_ref);
    return static_cast<int>(tk + h_ + 0.5);
  }

  // Splits the columns into window runs: runs_[r] = {first index, u0}, r < run_count; false if a
  // window does not span exactly m pixels.
  bool find_runs(std::size_t e, const EdgeLine& line, int s_lo, int count, int m,
                 int& run_count) noexcept;

  bool fast_levels(std::size_t e, const EdgeLine& line, int s_lo, int s_hi, int step,
                   LevelSums& sub_sums, LevelSums& fea_sums) noexcept;

  // The fast path profile by profile (left and right edges, sparse passes): per profile the
  // integers g0 = first - final pixel and g1 = the pixels after the first, w0 (into d), and the
  // level sums; false if a window does not span exactly m pixels.
  bool profile_levels(std::size_t e, const EdgeLine& line, int s_lo, int count, int step, int m,
                      LevelSums& sub_sums, LevelSums& fea_sums) noexcept;

  // Positions d of a fast edge and its robust line; the new line into `line`.
  // `gain`: K(σ) of the pixel locking to take off (0: none).
  bool fast_edge(std::size_t e, EdgeLine& line, int s_lo, int step, std::size_t n,
                 const LevelSums::Line& b, const LevelSums::Line& f, double gain,
                 bool keep_points) noexcept;

  // The feature's blur from the ratio ρ (pixel_locking.hpp) of `kProfiles` profiles on each edge
  // that `use` marks, about the lines `lines`, with the read noise's share taken off; NaN where
  // no profile lies wholly inside the image.
  template <int kProfiles>
  [[nodiscard]] double measure_blur(const EdgeLine* lines, const std::array<bool, 4>& use,
                                    const std::array<int, 4>& lo,
                                    const std::array<int, 4>& hi) const noexcept;

#if defined(__SSE2__)
  // fit_edge_line() on the points (j, d[j]), j = 0 .. n - 1, given Σd and Σj·d: least squares,
  // then twice the gate max(k·1.4826·MAD, tolerance) and a refit, stopping when nothing changes.
  EdgeLine robust_fit(const float* d, std::size_t n, double sum_d, double sum_jd) noexcept;
#endif

  // Whether another feature's edge lies close beyond this edge's substrate level region (a gap
  // narrower than about 6 px at a moderate blur): its blur then reaches the region, and the
  // substrate level it gives is off by a share of the contrast. The 2 px beyond the region, at
  // three profiles along the edge (what fits of them, at the image border), against the level
  // sums `sub` and `fea` of the pass: a difference above a tenth of the contrast says so. Unknown
  // without level samples or where less than half a pixel of those is inside the image: a
  // neighbour cut off by the border may have its blur inside.
  [[nodiscard]] Neighbour neighbour_beyond(std::size_t e, const EdgeLine& line, int s_lo, int s_hi,
                                           const LevelSums& sub,
                                           const LevelSums& fea) const noexcept;

  // The substrate level along edge e, which has no clear one of its own (neighbour_beyond()),
  // from the clear edges of the feature (`levels`: their own lines) — the perpendicular pair's
  // lines where they meet it, carried to it by the shading's slopes (`shading_slope`, d ln V / dt
  // across it, and `along_slope`, d ln V / ds: shading_slopes()), or the opposite edge's, carried
  // where two estimates of d ln V / dt agree — else its own samples or, without any, the
  // perpendicular pair's mean. False if there are no samples at all.
  bool borrowed_substrate(std::size_t e, const EdgeLine* lines,
                          const std::array<EdgeLevels, 4>& levels,
                          const std::array<LevelSums, 4>& sub, const std::array<int, 4>& lo,
                          const std::array<int, 4>& hi, double gap_substrate, double shading_slope,
                          double along_slope, LevelSums::Line& out) const noexcept;

  // The per-profile path: window_sum() and the level pixels, each checked against the image.
  void general_edge(std::size_t e, const EdgeLine& line, int s_lo, int s_hi, int step,
                    std::size_t& n, LevelSums& sub, LevelSums& fea) noexcept;

  // The edge points of an edge whose windows and level pixels all lie inside the image: the sums
  // of general_edge() without its per-pixel checks. False if the edge does not qualify.
  bool inner_edge(std::size_t e, const EdgeLine& line, int s_lo, int s_hi, int step, std::size_t& n,
                  LevelSums& sub_sums, LevelSums& fea_sums) noexcept;

  // Columns i .. j - 1 of a top or bottom edge with window rows u0 .. u1 (window centres t): the
  // window's first, inner and final pixels, and the level regions' sums.
  void columns(const std::uint8_t* origin, std::ptrdiff_t across, int i, int j, int u0, int u1,
               const double* __restrict t, std::int32_t* __restrict first,
               std::int32_t* __restrict whole, std::int32_t* __restrict final,
               SideSums& sides) const noexcept;

  // The positions of an inner edge with a whole-pixel window (g0, g1, bias), two at a time, and
  // the sums of the fit's first least-squares pass relative to the first point.
  // `gain`: K(σ) of the pixel locking to take off (0: none).
  LineSums packed_positions(std::size_t e, std::size_t n, const LevelSums::Line& b,
                            const LevelSums::Line& f, double gain) noexcept;

  // The gap beyond an edge of a feature that no substrate clear of neighbours surrounds (every
  // edge's gap narrower than the level regions need), from the mean of its n profiles, listed
  // in the scratch (s): false if its contrast is under 4 grey, or no neighbour's edge is within
  // reach (the profile does not come back to the feature's level).
  bool measure_gap(std::size_t e, const EdgeLine& line, std::size_t n,
                   const LevelSums::Line& f_line, Gap& gap) const noexcept;

  // The edge's positions from its gap, profile by profile: the missing light's sum and first
  // moment give the gap's width and middle, and the edge lies half the width from the middle.
  // Into the scratch (s, t) for the profiles inside the image: their number.
  std::size_t gap_positions(std::size_t e, const EdgeLine& line, std::size_t n,
                            const LevelSums::Line& f_line, const Gap& gap) noexcept;

  // area_edge_position() for every point of an edge (sums, outside, half), with the fallback
  // levels where the local ones are too close.
  bool general_positions(std::size_t e, std::size_t n, const LevelSums::Line& b_line,
                         const LevelSums::Line& f_line, const Levels* fallback) noexcept;

  ConstGrayView image_;
  double h_;
  double m_;
  Scratch w_;
  const PixelLocking* locking_;
  double sharp_shading_;  // S of a sharp edge (pixel_locking.hpp), where the blur is unknown
  // Per edge: inner_edge() left first - final, whole + final and u0 + ½ + h in outside, sums and
  // half (else the window sum, zero and h).
  std::array<bool, 4> packed_{};
  std::array<int, 4> run_count_{};  // the fast path's window runs per edge
  std::array<bool, 4> columns_{};   // the fast path by columns (else profile by profile)
  bool bordered_ = false;           // general_edge() ran in the last run()
};

}  // namespace kiloservo::detect::pass
