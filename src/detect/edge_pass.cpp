// SPDX-License-Identifier: MIT
#include "edge_pass.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <span>

#include "kiloservo/core/kth_smallest.hpp"
#include "kiloservo/core/robust_gate.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace kiloservo::detect::pass {

namespace {

#if defined(__SSE2__)
// The level pairs of a top or bottom edge, 16 columns a step: the sums Σ pair and moments
// Σ i·pair of the two pixels before the window (low) and the two after it (high), in 32-bit
// lanes, added to the totals every 16 steps (a moment lane gains at most 4·510·32000 a step:
// before 2^31) and by flush().
class LevelPairLanes {
 public:
  LevelPairLanes(int first_column, SideSums& sides) noexcept
      : sides_(sides),
        idx_lo_(_mm_add_epi16(_mm_set1_epi16(static_cast<short>(first_column)),
                              _mm_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7))) {}

  // The next 16 columns: b1, b2 the rows one and two before the window, a1, a2 one and two after.
  void add(__m128i b1, __m128i b2, __m128i a1, __m128i a2) noexcept {
    const __m128i zero = _mm_setzero_si128();
    const __m128i ones = _mm_set1_epi16(1);
    const __m128i low_lo = _mm_add_epi16(_mm_unpacklo_epi8(b1, zero), _mm_unpacklo_epi8(b2, zero));
    const __m128i low_hi = _mm_add_epi16(_mm_unpackhi_epi8(b1, zero), _mm_unpackhi_epi8(b2, zero));
    const __m128i high_lo = _mm_add_epi16(_mm_unpacklo_epi8(a1, zero), _mm_unpacklo_epi8(a2, zero));
    const __m128i high_hi = _mm_add_epi16(_mm_unpackhi_epi8(a1, zero), _mm_unpackhi_epi8(a2, zero));
    const __m128i idx_hi = _mm_add_epi16(idx_lo_, _mm_set1_epi16(8));
    ls_ = _mm_add_epi32(ls_, _mm_madd_epi16(_mm_add_epi16(low_lo, low_hi), ones));
    hs_ = _mm_add_epi32(hs_, _mm_madd_epi16(_mm_add_epi16(high_lo, high_hi), ones));
    lm_ = _mm_add_epi32(
        lm_, _mm_add_epi32(_mm_madd_epi16(low_lo, idx_lo_), _mm_madd_epi16(low_hi, idx_hi)));
    hm_ = _mm_add_epi32(
        hm_, _mm_add_epi32(_mm_madd_epi16(high_lo, idx_lo_), _mm_madd_epi16(high_hi, idx_hi)));
    idx_lo_ = _mm_add_epi16(idx_lo_, _mm_set1_epi16(16));
    if (++steps_ == 16) flush();
  }

  void flush() noexcept {
    alignas(16) std::int32_t v[4][4];
    _mm_store_si128(reinterpret_cast<__m128i*>(v[0]), ls_);
    _mm_store_si128(reinterpret_cast<__m128i*>(v[1]), lm_);
    _mm_store_si128(reinterpret_cast<__m128i*>(v[2]), hs_);
    _mm_store_si128(reinterpret_cast<__m128i*>(v[3]), hm_);
    for (int l = 0; l < 4; ++l) {
      sides_.low += v[0][l];
      sides_.low_moment += v[1][l];
      sides_.high += v[2][l];
      sides_.high_moment += v[3][l];
    }
    ls_ = lm_ = hs_ = hm_ = _mm_setzero_si128();
    steps_ = 0;
  }

 private:
  SideSums& sides_;
  __m128i idx_lo_;  // the first column of the step, in each of 8 lanes (+ 0 .. 7)
  __m128i ls_ = _mm_setzero_si128(), lm_ = _mm_setzero_si128(), hs_ = _mm_setzero_si128(),
          hm_ = _mm_setzero_si128();
  int steps_ = 0;
};

// The fractional parts of the level regions (region_part()) of a run of top or bottom edge
// columns with windows of whole pixels, whose first pixel's weight w0 = w_c - c1·j is linear in
// the column j of a chunk and the final pixel's is 1 - w0. With D = first - far low and
// D' = final - far high, and the chunk's sums S_n = Σ j^n·D and S'_n:
//   Σ (1 - w0)·D = (1 - w_c)·S0 + c1·S1,   Σ j·(1 - w0)·D = (1 - w_c)·S1 + c1·S2,
//   Σ w0·D' = w_c·S'0 - c1·S'1,             Σ j·w0·D' = w_c·S'1 - c1·S'2.
// The sums are exact integers in 32-bit lanes, 16 columns a step: a chunk has at most kChunk
// columns, so that j² fits the 16-bit lanes of _mm_madd_epi16 (a lane of S2 gains at most
// 4·255·127² a step: 8 steps stay below 2^31).
class LevelPartLanes {
 public:
  static constexpr int kChunk = 128;

  // The next 16 columns of the chunk: the window's first and final rows, and the rows two beyond.
  void add(__m128i first, __m128i far_low, __m128i final, __m128i far_high) noexcept {
    const __m128i zero = _mm_setzero_si128();
    const __m128i dl0 =
        _mm_sub_epi16(_mm_unpacklo_epi8(first, zero), _mm_unpacklo_epi8(far_low, zero));
    const __m128i dl1 =
        _mm_sub_epi16(_mm_unpackhi_epi8(first, zero), _mm_unpackhi_epi8(far_low, zero));
    const __m128i dh0 =
        _mm_sub_epi16(_mm_unpacklo_epi8(final, zero), _mm_unpacklo_epi8(far_high, zero));
    const __m128i dh1 =
        _mm_sub_epi16(_mm_unpackhi_epi8(final, zero), _mm_unpackhi_epi8(far_high, zero));
    const __m128i ones = _mm_set1_epi16(1);
    const __m128i j1 = _mm_add_epi16(j0_, _mm_set1_epi16(8));
    const __m128i jj1 =
        _mm_add_epi16(jj0_, _mm_add_epi16(_mm_slli_epi16(j0_, 4), _mm_set1_epi16(64)));
    const auto sums = [&](__m128i d0, __m128i d1, __m128i* s) {
      s[0] = _mm_add_epi32(s[0], _mm_madd_epi16(_mm_add_epi16(d0, d1), ones));
      s[1] = _mm_add_epi32(s[1], _mm_add_epi32(_mm_madd_epi16(d0, j0_), _mm_madd_epi16(d1, j1)));
      s[2] = _mm_add_epi32(s[2], _mm_add_epi32(_mm_madd_epi16(d0, jj0_), _mm_madd_epi16(d1, jj1)));
    };
    sums(dl0, dl1, low_);
    sums(dh0, dh1, high_);
    // (j + 16)² = j² + 32·j + 256.
    jj0_ = _mm_add_epi16(jj0_, _mm_add_epi16(_mm_slli_epi16(j0_, 5), _mm_set1_epi16(256)));
    j0_ = _mm_add_epi16(j0_, _mm_set1_epi16(16));
  }

  // The chunk starting at column c, its first w0 `w_c`, into `sides`; then a new chunk.
  void flush(int c, double w_c, double c1, SideSums& sides) noexcept {
    alignas(16) std::int32_t v[6][4];
    for (int n = 0; n < 3; ++n) {
      _mm_store_si128(reinterpret_cast<__m128i*>(v[n]), low_[n]);
      _mm_store_si128(reinterpret_cast<__m128i*>(v[3 + n]), high_[n]);
    }
    double sum[6] = {};
    for (int n = 0; n < 6; ++n) sum[n] = static_cast<double>(v[n][0]) + v[n][1] + v[n][2] + v[n][3];
    const double low = (1.0 - w_c) * sum[0] + c1 * sum[1];
    const double low_m = (1.0 - w_c) * sum[1] + c1 * sum[2];
    const double high = w_c * sum[3] - c1 * sum[4];
    const double high_m = w_c * sum[4] - c1 * sum[5];
    sides.low_part += low;
    sides.low_part_moment += c * low + low_m;
    sides.high_part += high;
    sides.high_part_moment += c * high + high_m;
    *this = LevelPartLanes{};
  }

 private:
  __m128i j0_ = _mm_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7);       // the step's first 8 columns' j
  __m128i jj0_ = _mm_setr_epi16(0, 1, 4, 9, 16, 25, 36, 49);  // and their j²
  __m128i low_[3] = {_mm_setzero_si128(), _mm_setzero_si128(), _mm_setzero_si128()};
  __m128i high_[3] = {_mm_setzero_si128(), _mm_setzero_si128(), _mm_setzero_si128()};
};
#endif

// The regions' fractional parts of `count` profiles i, from their pixel differences d_low
// (first - far low) and d_high (final - far high) and first-pixel weights w0 (windows of whole
// pixels: the final pixel's weight is 1 - w0): Σ (1 - w0)·d_low, Σ w0·d_high and their
// i-moments, in float lanes added to the doubles every 256 profiles.
void region_parts(const std::int32_t* d_low, const std::int32_t* d_high, const float* w0, int count,
                  SideSums& sides) noexcept {
  int i = 0;
#if defined(__SSE2__)
  const auto load = [](const std::int32_t* p) {
    return _mm_cvtepi32_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
  };
  const auto total = [](__m128 v) {
    alignas(16) float f[4];
    _mm_store_ps(f, v);
    return static_cast<double>(f[0]) + f[1] + f[2] + f[3];
  };
  while (i + 4 <= count) {
    const int c = i;
    const __m128 one = _mm_set1_ps(1.0F), four = _mm_set1_ps(4.0F);
    __m128 low = _mm_setzero_ps(), low_m = _mm_setzero_ps();
    __m128 high = _mm_setzero_ps(), high_m = _mm_setzero_ps();
    __m128 j = _mm_setr_ps(0, 1, 2, 3);
    for (; i + 4 <= count && i - c < 256; i += 4) {
      const __m128 w = _mm_loadu_ps(w0 + i);
      const __m128 l = _mm_mul_ps(_mm_sub_ps(one, w), load(d_low + i));
      const __m128 h = _mm_mul_ps(w, load(d_high + i));
      low = _mm_add_ps(low, l);
      low_m = _mm_add_ps(low_m, _mm_mul_ps(j, l));
      high = _mm_add_ps(high, h);
      high_m = _mm_add_ps(high_m, _mm_mul_ps(j, h));
      j = _mm_add_ps(j, four);
    }
    const double l = total(low), h = total(high);
    sides.low_part += l;
    sides.low_part_moment += c * l + total(low_m);
    sides.high_part += h;
    sides.high_part_moment += c * h + total(high_m);
  }
#endif
  for (; i < count; ++i) {
    sides.add_parts(i, (1.0 - w0[i]) * d_low[i], static_cast<double>(w0[i]) * d_high[i]);
  }
}

// The grey sum of [a, a + 2] along a line of pixels (pixel u covering [u - ½, u + ½]), or NaN
// where a pixel of it lies beyond the line's ends.
double region_sum(const PixelLine& line, double a) noexcept {
  const int u = floor_int(a + 0.5);
  const double w = u + 0.5 - a;  // pixel u's share, in (0, 1]; pixel u + 2 has 1 - w
  if (u < line.first || (w < 1.0 ? u + 2 : u + 1) > line.last) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  const double sum = w * line.at(u) + line.at(u + 1);
  return w < 1.0 ? sum + (1.0 - w) * line.at(u + 2) : sum;
}

// Both sides' level sums from `count` profiles at k = s_lo + step·i, one level region (2 px) per
// profile on each side: Σk and Σk² in closed form. The feature on the +t side (kFeatureAfter) has
// the substrate before the window.
void side_level_sums(std::size_t e, std::int64_t count, std::int64_t s_lo, std::int64_t step,
                     const SideSums& sides, LevelSums& sub_sums, LevelSums& fea_sums) noexcept {
  const std::int64_t c = count, a = s_lo, st = step;
  const std::int64_t sum_i = c * (c - 1) / 2;
  const std::int64_t sum_ii = (c - 1) * c * (2 * c - 1) / 6;
  const std::int64_t ks = c * a + st * sum_i;
  const std::int64_t kss = c * a * a + 2 * a * st * sum_i + st * st * sum_ii;
  const auto sums = [&](std::int64_t v, std::int64_t v_moment, double part, double part_moment) {
    // Σk·v = a·Σv + step·Σi·v, the integer parts exactly.
    const double v_all = static_cast<double>(v) + part;
    const double kv = static_cast<double>(a * v + st * v_moment) +
                      (static_cast<double>(a) * part + static_cast<double>(st) * part_moment);
    return LevelSums{2 * c, 2 * ks, 2 * kss, v_all, kv};
  };
  const LevelSums low_sums =
      sums(sides.low, sides.low_moment, sides.low_part, sides.low_part_moment);
  const LevelSums high_sums =
      sums(sides.high, sides.high_moment, sides.high_part, sides.high_part_moment);
  sub_sums = kFeatureAfter[e] ? low_sums : high_sums;
  fea_sums = kFeatureAfter[e] ? high_sums : low_sums;
}

// Shading across an edge (shading_slopes()), measured with detect_accuracy when introduced: a
// baseline of 100 px keeps the "small 8×8 px" scene's RMS at 0.0154 px (with neither this nor the
// floor 0.0236, with a floor of 0.002 px alone 0.0220). The floor of 0.001 px keeps the unshaded
// scenes' RMS to the fourth decimal but "noise σ 8" (0.0240 → 0.0241 px; with no floor 0.0246,
// "squares 640×480" 0.0070 → 0.0073); "vignetting 60 %" goes from 0.0169 to 0.0095 px.
constexpr double kShadingBaseline = 100.0;  // px: √samples × distance
constexpr double kShadingFloorPx = 0.001;

// A first estimate of the blur from which the window may widen (edge_window.hpp: from σ 1.25 px):
// measured again on more profiles.
constexpr double kWideBlurPx = 0.9;

// An edge's level line from its samples over the profiles lo .. hi (LevelSums::line()): a slope
// only where the samples spread over most of the edge (evenly spread ones have a variance of a
// twelfth of the range squared).
LevelSums::Line level_line(const LevelSums& sums, int lo, int hi, bool linear) noexcept {
  const double range = hi - lo;
  return sums.line(linear, std::max(4.0, range * range / 25.0));
}

// The shading's relative slope across a pair of parallel edges, d ln V / dt (t from the first
// edge to the second), from the levels beyond both (the substrate's, where neither is crowded)
// and between them (the feature's): each pair of levels gives (v₂ - v₁) / (distance · mean),
// weighted by its inverse variance, samples × mean² × distance². A pair of levels whose baseline
// √samples × distance is below kShadingBaseline px is too noisy to use; the slope that is left
// is shrunk by kShadingFloorPx of the shift it makes, continuously (soft thresholding), so that
// an unshaded frame keeps its positions (`shading_k`: PixelLocking's S).
std::array<double, 2> shading_slopes(const EdgeLine* lines, const std::array<EdgeLevels, 4>& levels,
                                     const std::array<int, 4>& lo, const std::array<int, 4>& hi,
                                     double h, double shading_k) noexcept {
  std::array<double, 2> slope{};  // across the top and bottom edges, the left and right ones
  for (std::size_t pair = 0; pair < 2; ++pair) {
    const std::size_t e0 = 2 * pair, e1 = e0 + 1;
    const int s_from = std::max(lo[e0], lo[e1]), s_to = std::min(hi[e0], hi[e1]);
    if (s_to < s_from) continue;
    const double mid = 0.5 * (s_from + s_to);
    const double span = lines[e1].at(mid) - lines[e0].at(mid);
    double weight = 0.0, sum = 0.0;
    const auto add = [&](const LevelSums::Line& a, const LevelSums::Line& b, std::int64_t n_a,
                         std::int64_t n_b, double distance) {
      const double samples = static_cast<double>(std::min(n_a, n_b));
      const double reach = samples * distance * distance;  // the baseline squared
      if (samples < 2.0 || distance <= 0.0 || !(reach >= kShadingBaseline * kShadingBaseline)) {
        return;
      }
      const double va = a.at(mid), vb = b.at(mid);
      const double level = 0.5 * (va + vb);
      if (!(level >= 1.0)) return;
      // w·(vb - va)/(distance·level), w = reach·level²
      sum += reach * level * (vb - va) / distance;
      weight += reach * level * level;
    };
    // The substrate regions lie h + 1 px beyond each edge, the feature's h + 1 px inside.
    const EdgeLevels& l0 = levels[e0];
    const EdgeLevels& l1 = levels[e1];
    add(l0.substrate, l1.substrate, l0.substrate_samples, l1.substrate_samples,
        span + 2.0 * h + 2.0);
    add(l0.feature, l1.feature, l0.feature_samples, l1.feature_samples, span - 2.0 * h - 2.0);
    if (!(weight > 0.0)) continue;
    const double g = sum / weight;
    const double floor = kShadingFloorPx / shading_k;  // the slope whose shift is the floor
    slope[pair] = std::abs(g) > floor ? g - std::copysign(floor, g) : 0.0;
  }
  return slope;
}

}  // namespace

bool EdgePass::run(EdgeLine* lines, int step, const Levels* fallback, std::array<int, 4>& first,
                   std::array<int, 4>& count, Crowding& crowding, Blur& blur,
                   bool keep_points) noexcept {
  bordered_ = false;
  const std::array<Vec2, 4> c = corners_of(lines);
  const double ends[4][2] = {
      {c[0].x, c[1].x}, {c[2].x, c[3].x}, {c[0].y, c[2].y}, {c[1].y, c[3].y}};
  std::array<LevelSums, 4> sub{}, fea{};
  std::array<std::size_t, 4> n{};
  std::array<bool, 4> inner{};
  std::array<bool, 4> fast{};
  std::array<int, 4> lo{}, hi{};
  std::array<Neighbour, 4>& neighbour = crowding.edge;
  for (std::size_t e = 0; e < 4; ++e) {
    if (!(std::isfinite(ends[e][0]) && std::isfinite(ends[e][1]))) return false;
    const int limit = (kAlongX[e] ? image_.width() : image_.height()) - 1;
    // The corner margin, but at most a quarter of the edge: a small feature keeps half its edges.
    const double margin = std::min(m_, 0.25 * std::abs(ends[e][1] - ends[e][0]));
    const double lo_end = std::clamp(ends[e][0] + margin, -1.0, limit + 1.0);
    const double hi_end = std::clamp(ends[e][1] - margin, -1.0, limit + 1.0);
    // ceil and floor of values clamped to the image (floor_int(), no library call).
    const int s_lo = std::max(-floor_int(-lo_end), 0);
    const int s_hi = std::min(floor_int(hi_end), limit);
    lo[e] = s_lo;
    hi[e] = s_hi;
    fast[e] = fast_levels(e, lines[e], s_lo, s_hi, step, sub[e], fea[e]);
    if (fast[e]) {
      n[e] = static_cast<std::size_t>((s_hi - s_lo) / step + 1);
      hi[e] = s_lo + (static_cast<int>(n[e]) - 1) * step;  // the last profile
      continue;
    }
    inner[e] = inner_edge(e, lines[e], s_lo, s_hi, step, n[e], sub[e], fea[e]);
    if (!inner[e]) general_edge(e, lines[e], s_lo, s_hi, step, n[e], sub[e], fea[e]);
  }
  for (std::size_t e = 0; e < 4; ++e) {
    if (neighbour[e] == Neighbour::unmeasured) {
      neighbour[e] = neighbour_beyond(e, lines[e], lo[e], hi[e], sub[e], fea[e]);
    }
  }
  // A neighbour seen close beyond one of two parallel edges counts for both: they then take
  // their substrate levels alike, so that the errors they make still cancel in the centre (the
  // gaps of a regular pattern are alike on both sides; a decision near the threshold could
  // otherwise differ). An edge that cannot tell (at the image border: the 2 px beyond its
  // substrate region lie outside) is crowded on its own, unless the opposite edge is clear and its
  // own substrate region has samples for half its profiles at least: a regular pattern's gap there
  // is the opposite one's, and a level borrowed from 60 px away is off by the shading between
  // (AFeatureAtTheBorderOfAShadedBlurredFrameTakesItsSubstrateShaded: 0.72 px with 40 %
  // vignetting and σ 2.4 px).
  std::array<bool, 4> crowded{};
  for (std::size_t e = 0; e < 4; ++e) {
    const bool clear =
        neighbour[e] == Neighbour::clear ||
        (neighbour[e] == Neighbour::unknown && neighbour[e ^ 1u] == Neighbour::clear &&
         sub[e].n >= static_cast<std::int64_t>(n[e]));
    crowded[e] = !clear || neighbour[e ^ 1u] == Neighbour::close;
  }
  // No edge with the substrate clear beyond it: the gaps are measured whole (gap_positions()).
  bool all_crowded = true;
  for (std::size_t e = 0; e < 4; ++e) all_crowded = all_crowded && crowded[e];
  double gain = 0.0;                  // K(σ) of the pixel locking
  double shading_k = sharp_shading_;  // S(σ) (pixel_locking.hpp): a sharp edge's, σ unknown
  if (locking_ != nullptr) {
    if (std::isnan(blur.sigma_px)) {
      // On the edges clear of neighbours; where none is, on every edge inside the image: a
      // neighbour within the profile's reach makes the ratio larger and σ smaller, and a blur
      // whose own tails made every edge look crowded to the smallest window is measured so
      // (and its feature gets a wider window: edge_window.hpp).
      std::array<bool, 4> use{};
      bool any = false;
      for (std::size_t e = 0; e < 4; ++e) {
        use[e] = (fast[e] || inner[e]) && !crowded[e];
        any = any || use[e];
      }
      for (std::size_t e = 0; e < 4 && !any; ++e) use[e] = fast[e] || inner[e];
      // Two profiles an edge: the blur to a few per cent is all K(σ) needs. Where it may widen
      // the window (edge_window.hpp), the ratio changes little with σ and noise moves it more:
      // measured again on more profiles.
      blur.sigma_px = measure_blur<2>(lines, use, lo, hi);
      if (blur.sigma_px >= kWideBlurPx) blur.sigma_px = measure_blur<8>(lines, use, lo, hi);
    }
    if (std::isfinite(blur.sigma_px)) {
      const PixelLocking::Gains gains = locking_->gains(blur.sigma_px);
      gain = gains.locking;
      shading_k = gains.shading;
    }
  }
  // A feature that no clear substrate surrounds: each pair of parallel edges with neighbours close
  // beyond both is measured across its gaps (gap_positions()), and the gaps' deepest level is
  // the substrate for the other edges (the level regions beyond them lie against the
  // neighbours' edges, and their sums move steeply with the window's place there).
  std::array<bool, 4> gapped{};
  std::array<std::size_t, 4> gap_count{};
  double gap_level = 0.0;
  int gap_levels = 0;
  if (all_crowded) {
    std::array<bool, 4> measured{};
    std::array<Gap, 4> gaps{};
    std::array<LevelSums::Line, 4> f_lines{};
    for (std::size_t e = 0; e < 4; ++e) {
      if (neighbour[e] != Neighbour::close || n[e] < 3 || fea[e].n < 2) continue;
      if (fast[e]) {  // the fast path lists no profiles: every step from lo
        double* s = w_.s + w_.stride * e;
        for (std::size_t k = 0; k < n[e]; ++k) s[k] = lo[e] + static_cast<int>(k) * step;
      }
      f_lines[e] = level_line(fea[e], lo[e], hi[e], true);
      measured[e] = measure_gap(e, lines[e], n[e], f_lines[e], gaps[e]);
      if (measured[e]) {
        gap_level += gaps[e].deepest_level;
        ++gap_levels;
      }
    }
    // Gaps narrower than the window's reach beyond the edge plus the level region, h + 2 px, on
    // both sides: the neighbour's blur reaches into the window itself, and the pair is measured
    // across its gaps; wider ones keep the area positions, with the gaps' substrate level.
    for (std::size_t e = 0; e < 4; ++e) {
      const std::size_t o = e ^ 1u;
      if (!measured[e] || !measured[o]) continue;
      if (!(std::max(gaps[e].width_px, gaps[o].width_px) < h_ + 2.0)) continue;
      gap_count[e] = gap_positions(e, lines[e], n[e], f_lines[e], gaps[e]);
      gapped[e] = gap_count[e] >= 3;
    }
  }
  const double gap_substrate =
      gap_levels > 0 ? gap_level / gap_levels : std::numeric_limits<double>::quiet_NaN();
  // Each edge's level lines, then the shading across each pair of them, then the positions.
  std::array<EdgeLevels, 4> levels{};
  std::array<bool, 4> own_feature{};
  for (std::size_t e = 0; e < 4; ++e) {
    if (n[e] < 3) return false;
    // An edge without its own level samples (at the image border) borrows the perpendicular
    // pair's. A level line is extrapolated only a little beyond its samples: fitted where they
    // cover most of the edge (samples spread evenly over the profiles have a variance of a
    // twelfth of the range squared), else their mean. The levels of an edge that reaches the
    // image border come from the profiles still inside it; a slope fitted to those few and
    // extrapolated along the rest moved the positions by up to 0.2 px with a read noise of 2 grey
    // (a feature with an edge 2 px from the border, rotation 2°: detect_accuracy's worst centres).
    const std::size_t other = kAlongX[e] ? 2 : 0;
    const LevelSums* f = &fea[e];
    if (f->n < 2) f = fea[other].n >= fea[other + 1].n ? &fea[other] : &fea[other + 1];
    own_feature[e] = f == &fea[e];
    EdgeLevels& level = levels[e];
    if (f->n >= 1) {
      level.feature = level_line(*f, lo[e], hi[e], own_feature[e]);
    } else if (fallback != nullptr) {
      level.feature.mean_v = fallback->feature;
    } else {
      return false;
    }
    level.feature_samples = own_feature[e] ? fea[e].n : 0;
    // An edge clear of neighbours has its own substrate line; the others borrow one after the
    // shading's slopes are known (borrowed_substrate()).
    if (sub[e].n >= 2 && !crowded[e]) {
      level.substrate = level_line(sub[e], lo[e], hi[e], true);
      level.substrate_samples = sub[e].n;
    }
  }
  const std::array<double, 2> relative_slope = shading_slopes(lines, levels, lo, hi, h_, shading_k);
  for (std::size_t e = 0; e < 4; ++e) {
    if (levels[e].substrate_samples > 0) continue;
    if (!borrowed_substrate(e, lines, levels, sub, lo, hi, gap_substrate, relative_slope[e / 2],
                            relative_slope[1 - e / 2], levels[e].substrate)) {
      if (fallback == nullptr) return false;
      levels[e].substrate.mean_v = fallback->substrate;
    }
  }
  for (std::size_t e = 0; e < 4; ++e) {
    const std::size_t count_e = n[e];
    LevelSums::Line b_line = levels[e].substrate;
    LevelSums::Line f_line = levels[e].feature;
    const std::size_t base = w_.stride * e;
    double* s = w_.s + base;
    double* t = w_.t + base;
    if (gapped[e]) {
      first[e] = static_cast<int>(base);
      count[e] = static_cast<int>(gap_count[e]);
      lines[e] = fit_edge_line({s, gap_count[e]}, {t, gap_count[e]}, {w_.inlier, gap_count[e]},
                               {w_.residual, gap_count[e]});
      if (lines[e].inliers < 3) return false;
      continue;
    }
    // The shading across (shading_slopes()): both levels less Δ/(2h), Δ = (g₊ - g₋)·S the window
    // sum's shortfall, g = d ln V / dt times each level.
    const double across = relative_slope[e / 2] * (f_line.mean_v - b_line.mean_v) * shading_k *
                          (kFeatureAfter[e] ? 0.5 : -0.5) / h_;
    b_line.mean_v -= across;
    f_line.mean_v -= across;
    // The level lines are linear in s: when their gap is wide and of one sign at both ends, no
    // point falls back to the global levels.
    const double s_first = fast[e] ? lo[e] : s[0];
    const double s_last = fast[e] ? hi[e] : s[count_e - 1];
    const double gap_first = f_line.at(s_first) - b_line.at(s_first);
    const double gap_last = f_line.at(s_last) - b_line.at(s_last);
    const bool wide =
        (gap_first >= 2.0 && gap_last >= 2.0) || (gap_first <= -2.0 && gap_last <= -2.0);
    first[e] = static_cast<int>(base);
    count[e] = static_cast<int>(count_e);
    // Both levels the edge's own: the pixel locking's model holds (pixel_locking.hpp).
    const bool own_levels = !crowded[e] && own_feature[e];
    if (fast[e]) {
      if (wide) {
        if (!fast_edge(e, lines[e], lo[e], step, count_e, b_line, f_line, own_levels ? gain : 0.0,
                       keep_points)) {
          return false;
        }
        continue;
      }
      // Levels too close somewhere: the per-profile sums after all.
      std::size_t again = 0;
      LevelSums b_again, f_again;
      const int s_hi = std::min(lo[e] + (static_cast<int>(w_.stride) - 1) * step,
                                hi[e]);  // hi[e] is the last profile: the same profiles
      inner[e] = inner_edge(e, lines[e], lo[e], s_hi, step, again, b_again, f_again);
      if (!inner[e]) general_edge(e, lines[e], lo[e], s_hi, step, again, b_again, f_again);
      if (again != count_e) return false;
    }
    LineSums sums;
    const LineSums* first_sums = nullptr;
    if (wide && inner[e] && packed_[e]) {
      sums = packed_positions(e, count_e, b_line, f_line, own_levels ? gain : 0.0);
      first_sums = &sums;
    } else if (!general_positions(e, count_e, b_line, f_line, fallback)) {
      return false;
    }
    lines[e] = fit_edge_line({s, count_e}, {t, count_e}, {w_.inlier, count_e},
                             {w_.residual, count_e}, {}, first_sums);
    if (lines[e].inliers < 3) return false;
  }
  return true;
}

bool EdgePass::borrowed_substrate(std::size_t e, const EdgeLine* lines,
                                  const std::array<EdgeLevels, 4>& levels,
                                  const std::array<LevelSums, 4>& sub, const std::array<int, 4>& lo,
                                  const std::array<int, 4>& hi, double gap_substrate,
                                  double shading_slope, double along_slope,
                                  LevelSums::Line& out) const noexcept {
  const auto line_of = [&](std::size_t k, bool linear) {
    return level_line(sub[k], lo[k], hi[k], linear);
  };
  const auto clear = [&](std::size_t k) { return levels[k].substrate_samples > 0; };
  // The perpendicular pair's level lines where they meet this edge (its middle), joined by a line
  // along it: the substrate's shading (vignetting) across the feature is kept.
  const std::size_t other = kAlongX[e] ? 2 : 0;
  const double t_e = lines[e].at(0.5 * (lo[e] + hi[e]));
  // A perpendicular edge's level, taken some 6 px inside the feature (h + 1 px and the corner
  // margin from this edge's substrate region), is carried there by the shading's slope across
  // this edge (d ln V / dt: shading_slopes()). The opposite edge's line, some 30 to 70 px away,
  // is carried only as far as two estimates of that slope agree (below).
  // The middle of edge k's substrate region, h + 1 px beyond its line's middle.
  const auto substrate_region = [&](std::size_t k) {
    return lines[k].at(0.5 * (lo[k] + hi[k])) + (kFeatureAfter[k] ? -1.0 : 1.0) * (h_ + 1.0);
  };
  const double region = substrate_region(e);
  const auto carried = [&](double from) { return std::exp(shading_slope * (region - from)); };
  double at_s[2] = {}, value[2] = {};
  int found = 0;
  for (const std::size_t k : {other, other + 1}) {
    if (!clear(k)) continue;
    at_s[found] = lines[k].at(t_e);
    // At the end of that edge's samples, not beyond (the corner margin). Nearer their middle it
    // would be less noisy but miss the shading: with 30 % vignetting the substrate falls by ~3
    // grey over half a feature's width near the image border, 0.03 px on an edge.
    const double at = std::clamp(t_e, 1.0 * lo[k], 1.0 * hi[k]);
    value[found] = levels[k].substrate.at(at) * carried(at);
    ++found;
  }
  if (found == 2 && std::abs(at_s[1] - at_s[0]) >= 1.0) {
    out = {0.5 * (at_s[0] + at_s[1]), 0.5 * (value[0] + value[1]),
           (value[1] - value[0]) / (at_s[1] - at_s[0])};
    return true;
  }
  if (found >= 1) {
    // One level (or two too close to slope between): the shading's slope along this edge, from
    // the perpendicular pair (d ln V / ds), times it. Held constant along a 64 px edge near the
    // border of a 320 × 240 frame with 40 % vignetting, it had moved the edge by 0.45 px.
    const double mean = found == 2 ? 0.5 * (value[0] + value[1]) : value[0];
    const double at = found == 2 ? 0.5 * (at_s[0] + at_s[1]) : at_s[0];
    out = {at, mean, mean * along_slope};
    return true;
  }
  if (clear(e ^ 1u)) {  // the opposite edge's, along the same axis
    const std::size_t o = e ^ 1u;
    out = levels[o].substrate;
    // The shading's slope across this edge two ways: from the levels beyond and between the
    // pair (shading_slopes()) and along the perpendicular pair's substrate lines (crowded or not:
    // a neighbour's blur raises a level alike along a regular pattern's edge). Carried by the
    // smaller where they agree in sign, else not at all (a minmod limiter): with one of them alone
    // the noise of an unshaded frame moved the positions (shading_slopes()' alone: detect_accuracy
    // "dark on bright" largest error 0.025 → 0.048 px; the substrate lines' alone, weighted by
    // their samples: "blur σ 1.5" RMS 0.0101 → 0.0108 px), with neither a frame shaded 40 % at
    // the border kept errors of up to 0.6 px.
    double sum = 0.0;
    int lines_used = 0;
    for (const std::size_t k : {other, other + 1}) {
      if (sub[k].n < 8) continue;
      const LevelSums::Line l = line_of(k, true);
      if (!(l.mean_v >= 1.0)) continue;
      sum += l.slope / l.mean_v;
      ++lines_used;
    }
    const double along = lines_used > 0 ? sum / lines_used : 0.0;
    const double slope = along * shading_slope > 0.0
                             ? (std::abs(along) < std::abs(shading_slope) ? along : shading_slope)
                             : 0.0;
    if (slope != 0.0) {
      const double factor = std::exp(slope * (region - substrate_region(o)));
      out.mean_v *= factor;
      out.slope *= factor;
    }
    return true;
  }
  // No edge clear of neighbours: the gaps' deepest level where they were measured, else the
  // edge's own samples, else the perpendicular pair's.
  if (std::isfinite(gap_substrate)) {
    out = {0.0, gap_substrate, 0.0};
    return true;
  }
  if (sub[e].n >= 2) {
    out = line_of(e, true);
    return true;
  }
  const std::size_t k = sub[other].n >= sub[other + 1].n ? other : other + 1;
  if (sub[k].n < 1) return false;
  out = line_of(k, false);
  return true;
}

Neighbour EdgePass::neighbour_beyond(std::size_t e, const EdgeLine& line, int s_lo, int s_hi,
                                     const LevelSums& sub, const LevelSums& fea) const noexcept {
  if (s_hi < s_lo || sub.n < 2 || fea.n < 2) return Neighbour::unknown;
  // The substrate's and the feature's levels as their regions gave them (the pass's level sums),
  // and the 2 px beyond the substrate's region, [t + h + 2, t + h + 4] (on the -t side of an edge
  // with the feature after it), or what of them lies inside the image (half a pixel at least),
  // over their exact extent: the decision does not depend on where t falls on the pixel grid,
  // so the two sides of a feature, mirror images, decide alike.
  const bool after = kFeatureAfter[e];
  double far = 0.0, far_length = 0.0;
  for (int k = 0; k < 3; ++k) {
    const int s = s_lo + (s_hi - s_lo) * k / 2;
    const PixelLine p = profile(image_, kAlongX[e], s);
    const double t = line.at(s);
    const double lo = after ? t - h_ - 4.0 : t + h_ + 2.0;
    const int u = floor_int(lo + 0.5);
    if (u >= p.first && u + 2 <= p.last) {  // inside: weights w, 1, 1 - w
      const double w = u + 0.5 - lo;
      const std::uint8_t* q = p.origin + u * p.step;
      far += w * q[0] + q[p.step] + (1.0 - w) * q[2 * p.step];
      far_length += 2.0;
      continue;
    }
    const double from = std::max(lo, p.first - 0.5), to = std::min(lo + 2.0, p.last + 0.5);
    if (!(to - from >= 0.5)) return Neighbour::unknown;
    const WindowSum sum = window_sum(p, from, to);
    far += sum.inside;
    far_length += sum.inside_length;
  }
  const double near = sub.v / static_cast<double>(sub.n);
  const double feature = fea.v / static_cast<double>(fea.n);
  return std::abs(far / far_length - near) > 0.1 * std::abs(feature - near) ? Neighbour::close
                                                                            : Neighbour::clear;
}

bool EdgePass::find_runs(std::size_t e, const EdgeLine& line, int s_lo, int count, int m,
                         int& run_count) noexcept {
  std::int32_t* runs = w_.grey + (5 + 2 * e) * w_.stride;
  run_count = 0;
  for (int i = 0; i < count;) {
    const int u0 = window_start(line, s_lo + i);
    if (window_end(line, s_lo + i) - u0 != m) return false;
    int j = count - 1;
    if (window_start(line, s_lo + j) != u0 || window_end(line, s_lo + j) != u0 + m) {
      // Bisection: columns i .. lo_j have this run's window, hi_j does not.
      int lo_j = i, hi_j = j;
      while (hi_j - lo_j > 1) {
        const int mid = lo_j + (hi_j - lo_j) / 2;
        if (window_start(line, s_lo + mid) == u0 && window_end(line, s_lo + mid) == u0 + m) {
          lo_j = mid;
        } else {
          hi_j = mid;
        }
      }
      j = lo_j;
    }
    runs[2 * run_count] = i;
    runs[2 * run_count + 1] = u0;
    ++run_count;
    i = j + 1;
  }
  return true;
}

bool EdgePass::fast_levels(std::size_t e, const EdgeLine& line, int s_lo, int s_hi, int step,
                           LevelSums& sub_sums, LevelSums& fea_sums) noexcept {
#if defined(__SSE2__)
  if (w_.d == nullptr || s_hi < s_lo) return false;
  const int m = static_cast<int>(2.0 * h_);
  if (m != 2.0 * h_ || m < 2 || m > 16) return false;
  const int count = (s_hi - s_lo) / step + 1;
  if (count > 32000 || static_cast<std::size_t>(count) > w_.stride) return false;
  const double t_first = line.at(s_lo);
  const double t_last = line.at(s_lo + (count - 1) * step);
  const double t_min = std::min(t_first, t_last);
  const double t_max = std::max(t_first, t_last);
  const int extent = kAlongX[e] ? image_.height() : image_.width();
  if (!(t_min - h_ >= 1.5 + 1e-6) || !(t_max + h_ <= extent - 2.5 - 1e-6)) return false;
  columns_[e] = kAlongX[e] && step == 1;
  if (!columns_[e]) return profile_levels(e, line, s_lo, count, step, m, sub_sums, fea_sums);
  int run_count = 0;
  if (!find_runs(e, line, s_lo, count, m, run_count)) return false;
  run_count_[e] = run_count;
  const std::int32_t* runs = w_.grey + (5 + 2 * e) * w_.stride;
  const std::uint8_t* origin = image_.data() + s_lo;
  const std::ptrdiff_t across = image_.stride();
  SideSums sides;
  for (int r = 0; r < run_count; ++r) {
    const int i = runs[2 * r];
    const int j = r + 1 < run_count ? runs[2 * r + 2] : count;
    const int u0 = runs[2 * r + 1];
    const std::uint8_t* r0 = origin + u0 * across;
    const std::uint8_t* rm = origin + (u0 + m) * across;
    const std::uint8_t* b1 = r0 - across;
    const std::uint8_t* b2 = r0 - 2 * across;
    const std::uint8_t* a1 = rm + across;
    const std::uint8_t* a2 = rm + 2 * across;
    // The first pixel's weight in the window, as fast_edge() has it.
    const double w_first = u0 + 0.5 + h_ - (line.c0 + line.c1 * (s_lo + i - line.s_ref));
    LevelPairLanes pairs(i, sides);
    LevelPartLanes parts;
    int q = i;
    const auto load = [](const std::uint8_t* p) {
      return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
    };
    while (q + 16 <= j) {
      const int c = q;
      for (; q + 16 <= j && q - c < LevelPartLanes::kChunk; q += 16) {
        pairs.add(load(b1 + q), load(b2 + q), load(a1 + q), load(a2 + q));
        parts.add(load(r0 + q), load(b2 + q), load(rm + q), load(a2 + q));
      }
      parts.flush(c, w_first - line.c1 * (c - i), line.c1, sides);
    }
    pairs.flush();
    for (; q < j; ++q) {
      const double w0 = w_first - line.c1 * (q - i);
      sides.add_pairs(q, b1[q] + b2[q], a1[q] + a2[q]);
      sides.add_parts(q, region_part(r0[q], b2[q], w0), region_part(rm[q], a2[q], 1.0 - w0));
    }
  }
  side_level_sums(e, count, s_lo, 1, sides, sub_sums, fea_sums);
  return true;
#else
  (void)e, (void)line, (void)s_lo, (void)s_hi, (void)step, (void)sub_sums, (void)fea_sums;
  return false;
#endif
}

bool EdgePass::profile_levels(std::size_t e, const EdgeLine& line, int s_lo, int count, int step,
                              int m, LevelSums& sub_sums, LevelSums& fea_sums) noexcept {
  const bool along_x = kAlongX[e];
  std::int32_t* __restrict g0 = w_.grey + (5 + 2 * e) * w_.stride;
  std::int32_t* __restrict g1 = g0 + w_.stride;
  float* __restrict w0 = w_.d + w_.stride * e;
  const std::ptrdiff_t across = along_x ? image_.stride() : 1;  // from pixel u to u + 1
  const std::ptrdiff_t along = along_x ? step : step * image_.stride();
  const std::ptrdiff_t o1 = across, o2 = 2 * across, om = m * across;
  const std::ptrdiff_t om1 = om + across, om2 = om + 2 * across;
  const std::uint8_t* q = along_x ? image_.data() + s_lo : image_.row(s_lo);
  SideSums sides;
  // The window [t - h, t + h] covers u0 .. u0 + m with weights w0, 1, .., 1, 1 - w0, where
  // u0 = floor(t - h + ½) and w0 = u0 + 1 - (t - h + ½) lies in (0, 1]; t steps linearly.
  const double x_first = line.at(s_lo) - h_ + 0.5;
  const double x_step = line.c1 * step;
  // The regions' fractional parts: their pixel differences here, the weighted sums after.
  std::int32_t* __restrict d_low = w_.grey;  // inner_edge()'s scratch, free here
  std::int32_t* __restrict d_high = w_.grey + w_.stride;
  if (m == 4 && across == 1) {
    // The usual left or right edge: a row's 9 bytes at fixed offsets.
    for (int i = 0; i < count; ++i, q += along) {
      const double x = x_first + x_step * i;
      const int u0 = static_cast<int>(x);  // positive (checked by the caller)
      const std::uint8_t* p = q + u0;
      const int final_px = p[4];
      g0[i] = p[0] - final_px;
      g1[i] = p[1] + p[2] + p[3] + final_px;
      w0[i] = static_cast<float>((u0 + 1) - x);
      sides.add_pairs(i, p[-1] + p[-2], p[5] + p[6]);
      d_low[i] = p[0] - p[-2];
      d_high[i] = final_px - p[6];
    }
  } else {
    for (int i = 0; i < count; ++i, q += along) {
      const double x = x_first + x_step * i;
      const int u0 = static_cast<int>(x);
      const std::uint8_t* p = q + u0 * across;
      int inner = 0;
      for (int u = 1; u < m; ++u) inner += p[u * across];
      const int final_px = p[om];
      g0[i] = p[0] - final_px;
      g1[i] = inner + final_px;
      w0[i] = static_cast<float>((u0 + 1) - x);
      sides.add_pairs(i, p[-o1] + p[-o2], p[om1] + p[om2]);
      d_low[i] = p[0] - p[-o2];
      d_high[i] = final_px - p[om2];
    }
  }
  region_parts(d_low, d_high, w0, count, sides);
  side_level_sums(e, count, s_lo, step, sides, sub_sums, fea_sums);
  return true;
}

bool EdgePass::fast_edge(std::size_t e, EdgeLine& line, int s_lo, int step, std::size_t n,
                         const LevelSums::Line& b, const LevelSums::Line& f, double gain,
                         bool keep_points) noexcept {
#if defined(__SSE2__)
  const int m = static_cast<int>(2.0 * h_);
  const int count = static_cast<int>(n);
  const std::int32_t* runs = w_.grey + (5 + 2 * e) * w_.stride;
  const int run_count = run_count_[e];
  float* __restrict d = w_.d + w_.stride * e;
  const std::uint8_t* origin = image_.data() + s_lo;
  const std::ptrdiff_t across = image_.stride();
  const double sign = kFeatureAfter[e] ? -1.0 : 1.0;
  // d = (g1 + w0·g0 - h·(b + f)) / (sign·(f - b)), with g0 = first - final pixel, g1 = the
  // pixels after the first, w0 = u0 + ½ + h - t; b + f and f - b linear in the index j.
  const double k0 = s_lo;
  const float p_first = static_cast<float>(h_ * (b.at(k0) + f.at(k0)));
  const float p_slope = static_cast<float>(h_ * (b.slope + f.slope) * step);
  const float q_first = static_cast<float>(sign * (f.at(k0) - b.at(k0)));
  const float q_slope = static_cast<float>(sign * (f.slope - b.slope) * step);
  const float c1 = static_cast<float>(line.c1);
  const __m128 vpf = _mm_set1_ps(p_first), vps = _mm_set1_ps(p_slope);
  const __m128 vqf = _mm_set1_ps(q_first), vqs = _mm_set1_ps(q_slope);
  const __m128 vc1 = _mm_set1_ps(c1);
  const __m128 step4 = _mm_set1_ps(4.0F);
  // The pixel locking K·g(w0) off each position (pixel_locking.hpp; gain 0: none).
  const __m128 vk = _mm_set1_ps(static_cast<float>(gain)), vone = _mm_set1_ps(1.0F),
               vhalf = _mm_set1_ps(0.5F);
  const auto unlocked = [&](__m128 dv, __m128 w0) {
    const __m128 shape = _mm_mul_ps(_mm_mul_ps(_mm_sub_ps(w0, vhalf), w0), _mm_sub_ps(vone, w0));
    return _mm_sub_ps(dv, _mm_mul_ps(vk, shape));
  };
  const auto unlocked1 = [gain](float dq, float w0) {
    return dq - static_cast<float>(gain * PixelLocking::shape(w0));
  };
  const __m128i zero = _mm_setzero_si128();
  __m128 sd = _mm_setzero_ps(), sjd = _mm_setzero_ps();
  double sum_d = 0.0, sum_jd = 0.0;
  if (!columns_[e]) {
    // Profile by profile: g0, g1 and w0 (in d) from profile_levels(), 4 at a time.
    const std::int32_t* __restrict g0 = w_.grey + (5 + 2 * e) * w_.stride;
    const std::int32_t* __restrict g1 = g0 + w_.stride;
    __m128 jg = _mm_setr_ps(0, 1, 2, 3);
    int q = 0;
    for (; q + 4 <= count; q += 4) {
      const __m128 a0 = _mm_cvtepi32_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(g0 + q)));
      const __m128 a1 = _mm_cvtepi32_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(g1 + q)));
      const __m128 w0 = _mm_loadu_ps(d + q);
      const __m128 inside = _mm_add_ps(a1, _mm_mul_ps(w0, a0));
      const __m128 num = _mm_sub_ps(inside, _mm_add_ps(vpf, _mm_mul_ps(vps, jg)));
      const __m128 den = _mm_add_ps(vqf, _mm_mul_ps(vqs, jg));
      const __m128 dv = unlocked(_mm_div_ps(num, den), w0);
      _mm_storeu_ps(d + q, dv);
      sd = _mm_add_ps(sd, dv);
      sjd = _mm_add_ps(sjd, _mm_mul_ps(jg, dv));
      jg = _mm_add_ps(jg, step4);
    }
    for (; q < count; ++q) {
      const float jf = static_cast<float>(q);
      const float inside = static_cast<float>(g1[q]) + d[q] * static_cast<float>(g0[q]);
      const float dq =
          unlocked1((inside - (p_first + p_slope * jf)) / (q_first + q_slope * jf), d[q]);
      d[q] = dq;
      sum_d += dq;
      sum_jd += static_cast<double>(jf) * dq;
    }
  }
  for (int r = 0; r < (columns_[e] ? run_count : 0); ++r) {
    const int i = runs[2 * r];
    const int j = r + 1 < run_count ? runs[2 * r + 2] : count;
    const int u0 = runs[2 * r + 1];
    const float w_first =
        static_cast<float>(u0 + 0.5 + h_ - (line.c0 + line.c1 * (k0 + i - line.s_ref)));
    const __m128 vwf = _mm_set1_ps(w_first);
    const std::uint8_t* r0 = origin + u0 * across;
    const std::uint8_t* rm = origin + (u0 + m) * across;
    int q = i;
    for (; q + 16 <= j; q += 16) {
      const auto load = [q](const std::uint8_t* p) {
        return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + q));
      };
      const __m128i x0 = load(r0), xm = load(rm);
      __m128i g1_lo = _mm_unpacklo_epi8(xm, zero), g1_hi = _mm_unpackhi_epi8(xm, zero);
      const __m128i g0_lo = _mm_sub_epi16(_mm_unpacklo_epi8(x0, zero), g1_lo);
      const __m128i g0_hi = _mm_sub_epi16(_mm_unpackhi_epi8(x0, zero), g1_hi);
      for (int u = 1; u < m; ++u) {
        const __m128i x = load(r0 + u * across);
        g1_lo = _mm_add_epi16(g1_lo, _mm_unpacklo_epi8(x, zero));
        g1_hi = _mm_add_epi16(g1_hi, _mm_unpackhi_epi8(x, zero));
      }
      const __m128i g0s[4] = {_mm_srai_epi32(_mm_unpacklo_epi16(g0_lo, g0_lo), 16),
                              _mm_srai_epi32(_mm_unpackhi_epi16(g0_lo, g0_lo), 16),
                              _mm_srai_epi32(_mm_unpacklo_epi16(g0_hi, g0_hi), 16),
                              _mm_srai_epi32(_mm_unpackhi_epi16(g0_hi, g0_hi), 16)};
      const __m128i g1s[4] = {_mm_unpacklo_epi16(g1_lo, zero), _mm_unpackhi_epi16(g1_lo, zero),
                              _mm_unpacklo_epi16(g1_hi, zero), _mm_unpackhi_epi16(g1_hi, zero)};
      __m128 jg = _mm_add_ps(_mm_set1_ps(static_cast<float>(q)), _mm_setr_ps(0, 1, 2, 3));
      __m128 jr = _mm_add_ps(_mm_set1_ps(static_cast<float>(q - i)), _mm_setr_ps(0, 1, 2, 3));
      for (int v = 0; v < 4; ++v) {
        const __m128 w0 = _mm_sub_ps(vwf, _mm_mul_ps(vc1, jr));
        const __m128 inside =
            _mm_add_ps(_mm_cvtepi32_ps(g1s[v]), _mm_mul_ps(w0, _mm_cvtepi32_ps(g0s[v])));
        const __m128 num = _mm_sub_ps(inside, _mm_add_ps(vpf, _mm_mul_ps(vps, jg)));
        const __m128 den = _mm_add_ps(vqf, _mm_mul_ps(vqs, jg));
        const __m128 dv = unlocked(_mm_div_ps(num, den), w0);
        _mm_storeu_ps(d + q + 4 * v, dv);
        sd = _mm_add_ps(sd, dv);
        sjd = _mm_add_ps(sjd, _mm_mul_ps(jg, dv));
        jg = _mm_add_ps(jg, step4);
        jr = _mm_add_ps(jr, step4);
      }
    }
    for (; q < j; ++q) {
      const int first_px = r0[q];
      const int final_px = rm[q];
      int inner = 0;
      for (int u = 1; u < m; ++u) inner += r0[u * across + q];
      const float jf = static_cast<float>(q);
      const float w0 = w_first - c1 * static_cast<float>(q - i);
      const float inside =
          static_cast<float>(inner + final_px) + w0 * static_cast<float>(first_px - final_px);
      const float dq =
          unlocked1((inside - (p_first + p_slope * jf)) / (q_first + q_slope * jf), w0);
      d[q] = dq;
      sum_d += dq;
      sum_jd += static_cast<double>(jf) * dq;
    }
  }
  alignas(16) float lanes_d[4], lanes_jd[4];
  _mm_store_ps(lanes_d, sd);
  _mm_store_ps(lanes_jd, sjd);
  for (int l = 0; l < 4; ++l) {
    sum_d += lanes_d[l];
    sum_jd += lanes_jd[l];
  }
  const EdgeLine fit = robust_fit(d, n, sum_d, sum_jd);
  if (fit.inliers < 3) return false;
  // t' = window line + d: the sum of the two lines.
  EdgeLine out = fit;
  out.s_ref = k0 + step * fit.s_ref;  // s = k0 + step·j
  out.c1 = line.c1 + fit.c1 / step;
  out.c0 = line.at(out.s_ref) + fit.c0;
  if (keep_points) {
    double* s = w_.s + w_.stride * e;
    double* t = w_.t + w_.stride * e;
    std::size_t i = 0;
    const __m128d lc0 = _mm_set1_pd(line.c0), lc1 = _mm_set1_pd(line.c1);
    const __m128d vref = _mm_set1_pd(line.s_ref), two = _mm_set1_pd(2.0 * step);
    __m128d kv = _mm_setr_pd(k0, k0 + step);
    for (; i + 2 <= n; i += 2) {
      const __m128 dv = _mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(d + i)));
      _mm_storeu_pd(s + i, kv);
      _mm_storeu_pd(t + i, _mm_add_pd(_mm_add_pd(lc0, _mm_mul_pd(lc1, _mm_sub_pd(kv, vref))),
                                      _mm_cvtps_pd(dv)));
      kv = _mm_add_pd(kv, two);
    }
    for (; i < n; ++i) {
      const double k = k0 + static_cast<double>(step) * static_cast<double>(i);
      s[i] = k;
      t[i] = line.c0 + line.c1 * (k - line.s_ref) + d[i];
    }
  }
  line = out;
  return true;
#else
  (void)e, (void)line, (void)s_lo, (void)step, (void)n, (void)b, (void)f, (void)gain,
      (void)keep_points;
  return false;
#endif
}

#if defined(__SSE2__)
EdgeLine EdgePass::robust_fit(const float* d, std::size_t n, double sum_d, double sum_jd) noexcept {
  const EdgeFitOptions options;
  EdgeLine line;
  line.points = static_cast<int>(n);
  std::uint8_t* inlier = w_.inlier;  // set once a point is about to go
  float* res = w_.residual_f;
  if (n < 2) return line;
  const double dn = static_cast<double>(n);
  const double sj = dn * (dn - 1.0) / 2.0;
  const double sjj = (dn - 1.0) * dn * (2.0 * dn - 1.0) / 6.0;
  const auto solve = [&line](double w, double s1, double s2, double t1, double st) {
    if (w < 2.0) return false;
    const double ms = s1 / w;
    const double mt = t1 / w;
    const double sss = s2 - s1 * ms;
    const double sst = st - s1 * mt;
    line.s_ref = ms;
    line.c0 = mt;
    line.c1 = sss > 0.0 ? sst / sss : 0.0;
    line.inliers = static_cast<int>(w);
    return true;
  };
  solve(dn, sj, sjj, sum_d, sum_jd);
  const auto residual_at = [&line](std::size_t j, float dj) {
    return static_cast<double>(dj) - line.at(static_cast<double>(j));
  };
  const double k = options.reject_sigmas * kSigmaPerMedianAbs;
  bool all = true;
  double all_sum_sq = 0.0;
  for (int pass = 0; pass < 2; ++pass) {
    std::size_t count = 0;
    if (all) {
      // |r| in floats, 4 at a time; the largest and Σr².
      const float a = static_cast<float>(line.c0 - line.c1 * line.s_ref);
      const __m128 va = _mm_set1_ps(a), vb = _mm_set1_ps(static_cast<float>(line.c1));
      const __m128 magnitude = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
      __m128 jv = _mm_setr_ps(0, 1, 2, 3);
      __m128 largest4 = _mm_setzero_ps(), sq4 = _mm_setzero_ps();
      std::size_t i = 0;
      for (; i + 4 <= n; i += 4) {
        const __m128 r = _mm_sub_ps(_mm_loadu_ps(d + i), _mm_add_ps(va, _mm_mul_ps(vb, jv)));
        const __m128 mag = _mm_and_ps(r, magnitude);
        _mm_storeu_ps(res + i, mag);
        largest4 = _mm_max_ps(largest4, mag);
        sq4 = _mm_add_ps(sq4, _mm_mul_ps(r, r));
        jv = _mm_add_ps(jv, _mm_set1_ps(4.0F));
      }
      alignas(16) float l4[4], q4[4];
      _mm_store_ps(l4, largest4);
      _mm_store_ps(q4, sq4);
      float largest = std::max(std::max(l4[0], l4[1]), std::max(l4[2], l4[3]));
      all_sum_sq = static_cast<double>(q4[0]) + q4[1] + q4[2] + q4[3];
      for (; i < n; ++i) {
        const float r = d[i] - (a + static_cast<float>(line.c1) * static_cast<float>(i));
        res[i] = std::abs(r);
        largest = std::max(largest, res[i]);
        all_sum_sq += static_cast<double>(r) * r;
      }
      count = n;
      if (largest <= options.min_tolerance_px) break;
      // As fit_edge_line(): every point stays when at most half have k·r below the largest.
      const __m128 vk = _mm_set1_ps(static_cast<float>(k));
      const __m128 vl = _mm_set1_ps(largest);
      __m128i below4 = _mm_setzero_si128();
      std::size_t j = 0;
      for (; j + 4 <= n; j += 4) {
        below4 = _mm_sub_epi32(
            below4, _mm_castps_si128(_mm_cmplt_ps(_mm_mul_ps(vk, _mm_loadu_ps(res + j)), vl)));
      }
      alignas(16) std::int32_t b4[4];
      _mm_store_si128(reinterpret_cast<__m128i*>(b4), below4);
      std::size_t below = static_cast<std::size_t>(b4[0] + b4[1] + b4[2] + b4[3]);
      for (; j < n; ++j) below += static_cast<float>(k) * res[j] < largest ? 1u : 0u;
      if (below <= n / 2) break;
    } else {
      for (std::size_t i = 0; i < n; ++i) {
        res[count] = static_cast<float>(std::abs(residual_at(i, d[i])));
        count += inlier[i];
      }
    }
    const float median = kth_smallest(std::span<float>{res, count}, count / 2);
    const double gate =
        robust_gate(static_cast<double>(median), options.reject_sigmas, options.min_tolerance_px);
    if (all) std::fill(inlier, inlier + n, std::uint8_t{1});
    // The gate on every point, 4 at a time; the kept points' sums are every point's less the
    // rejected ones' (a few), in doubles.
    bool changed = false;
    double rw = 0, rs1 = 0, rs2 = 0, rt1 = 0, rst = 0;
    const auto reject = [&](std::size_t i) {
      const double x = static_cast<double>(i);
      rw += 1.0;
      rs1 += x;
      rs2 += x * x;
      rt1 += static_cast<double>(d[i]);
      rst += x * static_cast<double>(d[i]);
    };
    {
      const float a = static_cast<float>(line.c0 - line.c1 * line.s_ref);
      const float b = static_cast<float>(line.c1);
      const float g = static_cast<float>(gate);
      const __m128 va = _mm_set1_ps(a), vb = _mm_set1_ps(b), vg = _mm_set1_ps(g);
      const __m128 magnitude = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
      __m128 jv = _mm_setr_ps(0, 1, 2, 3);
      std::size_t i = 0;
      for (; i + 4 <= n; i += 4) {
        const __m128 r = _mm_sub_ps(_mm_loadu_ps(d + i), _mm_add_ps(va, _mm_mul_ps(vb, jv)));
        const int keep = _mm_movemask_ps(_mm_cmple_ps(_mm_and_ps(r, magnitude), vg));
        // The flags as they were (all set in the first pass): rewritten only where they change.
        const int was =
            all ? 0xf
                : inlier[i] | (inlier[i + 1] << 1) | (inlier[i + 2] << 2) | (inlier[i + 3] << 3);
        if (keep != was) {
          changed = true;
          for (std::size_t l = 0; l < 4; ++l) {
            inlier[i + l] = static_cast<std::uint8_t>((keep >> l) & 1);
          }
        }
        if (keep != 0xf) {
          for (std::size_t l = 0; l < 4; ++l) {
            if (((keep >> l) & 1) == 0) reject(i + l);
          }
        }
        jv = _mm_add_ps(jv, _mm_set1_ps(4.0F));
      }
      for (; i < n; ++i) {
        const float r = d[i] - (a + b * static_cast<float>(i));
        const std::uint8_t flag = std::abs(r) <= g ? 1 : 0;
        changed = changed || flag != inlier[i];
        inlier[i] = flag;
        if (flag == 0) reject(i);
      }
    }
    if (!changed) break;
    all = false;
    if (!solve(dn - rw, sj - rs1, sjj - rs2, sum_d - rt1, sum_jd - rst)) return line;
  }
  if (all) {
    line.rms_px = line.inliers > 2 ? std::sqrt(all_sum_sq / (line.inliers - 2)) : 0.0;
    return line;
  }
  double total = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = residual_at(i, d[i]);
    total += inlier[i] ? r * r : 0.0;
  }
  line.rms_px = line.inliers > 2 ? std::sqrt(total / (line.inliers - 2)) : 0.0;
  return line;
}
#endif

template <int kProfiles>
double EdgePass::measure_blur(const EdgeLine* lines, const std::array<bool, 4>& use,
                              const std::array<int, 4>& lo,
                              const std::array<int, 4>& hi) const noexcept {
  const int reach = locking_->reach_px();
  std::int64_t sum_sq = 0;
  std::int64_t span_sq = 0;
  std::int64_t diffs = 0, spans = 0;  // the squares summed in each
  // The read noise, from the second differences along the edge between a profile and its two
  // neighbours: each has variance 6 σn². A straight edge's shift from one profile to the next
  // cancels; what remains, c1² times the profile's second derivative, is at most 0.5 grey for
  // 160 grey of contrast, σ 0.8 px and 5°.
  std::int64_t noise_sq = 0, noise_n = 0;
  for (std::size_t e = 0; e < 4; ++e) {
    if (!use[e]) continue;
    const int limit = (kAlongX[e] ? image_.width() : image_.height()) - 1;
    for (int k = 0; k < kProfiles; ++k) {
      const int at = lo[e] + (hi[e] - lo[e]) * (2 * k + 1) / (2 * kProfiles);
      const PixelLine line = profile(image_, kAlongX[e], at);
      const int centre = floor_int(lines[e].at(at) + 0.5);
      if (centre - reach < line.first || centre + reach > line.last) continue;
      const std::uint8_t* p = line.origin + (centre - reach) * line.step;
      int previous = p[0];
      for (int u = 1; u <= 2 * reach; ++u) {
        const int v = p[u * line.step];
        sum_sq += (v - previous) * (v - previous);
        previous = v;
      }
      const int span = previous - p[0];
      span_sq += span * span;
      diffs += 2 * reach;
      ++spans;
      if (at < 1 || at + 1 > limit) continue;
      const std::ptrdiff_t along = kAlongX[e] ? 1 : image_.stride();  // to the next profile
      for (int u = 0; u <= 2 * reach; ++u) {
        const std::uint8_t* q = p + u * line.step;
        const int d2 = q[-along] - 2 * q[0] + q[along];
        noise_sq += d2 * d2;
        ++noise_n;
      }
    }
  }
  if (span_sq <= 0) return std::numeric_limits<double>::quiet_NaN();
  // Noise adds 2 σn² to each square of a difference, of the ratio's top and bottom alike: taken
  // off (σn 3.2 grey, 80 grey of contrast, σ 2.3 px: the ratio gave σ 1.0 to 1.8 px, now 2.1 to
  // 2.6 px, on a 640 × 480 frame's features; σn 5.1 grey, σ 2.4 px: 0.6 to 0.9 px, now 2.5 px
  // on average, TheBlurIsMeasuredLessTheReadNoise).
  const double two_var =
      noise_n > 0 ? static_cast<double>(noise_sq) / (3.0 * static_cast<double>(noise_n)) : 0.0;
  const double top = static_cast<double>(sum_sq) - two_var * static_cast<double>(diffs);
  const double bottom = static_cast<double>(span_sq) - two_var * static_cast<double>(spans);
  if (!(bottom > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  return locking_->blur_from_ratio(std::max(top, 0.0) / bottom);
}

void EdgePass::general_edge(std::size_t e, const EdgeLine& line, int s_lo, int s_hi, int step,
                            std::size_t& n, LevelSums& sub, LevelSums& fea) noexcept {
  bordered_ = true;
  const bool along_x = kAlongX[e];
  LevelSums& low = kFeatureAfter[e] ? sub : fea;  // the levels on the -t side
  LevelSums& high = kFeatureAfter[e] ? fea : sub;
  const std::size_t base = w_.stride * e;
  double* s = w_.s + base;
  double* t = w_.t + base;
  double* half = w_.half + base;
  double* sums = w_.sums + base;
  double* outside = w_.outside + base;
  n = 0;
  for (int k = s_lo; k <= s_hi && n < w_.stride; k += step) {
    const PixelLine pl = profile(image_, along_x, k);
    const double t0 = line.at(k);
    // Near the image border the window shrinks symmetrically: the blur tails it cuts off then
    // cancel, where filling the missing pixels with the substrate level would not.
    const double hk = std::min({h_, t0 + 0.5, pl.last + 0.5 - t0});
    if (hk < 0.5) continue;
    const WindowSum sum = window_sum(pl, t0 - hk, t0 + hk);
    s[n] = k;
    t[n] = t0;
    half[n] = hk;
    sums[n] = sum.inside;
    outside[n] = sum.outside_length;
    ++n;
    // Levels from the 2 px beyond each end of the full window, where they lie inside the image.
    if (const double v = region_sum(pl, t0 - h_ - 2.0); !std::isnan(v)) low.add_pair_of(2, k, v);
    if (const double v = region_sum(pl, t0 + h_); !std::isnan(v)) high.add_pair_of(2, k, v);
  }
}

bool EdgePass::inner_edge(std::size_t e, const EdgeLine& line, int s_lo, int s_hi, int step,
                          std::size_t& n, LevelSums& sub_sums, LevelSums& fea_sums) noexcept {
  const bool along_x = kAlongX[e];
  const double h = h_;
  const std::size_t stride = w_.stride;
  if (s_hi < s_lo) return false;
  const int count = (s_hi - s_lo) / step + 1;
  if (static_cast<std::size_t>(count) > stride || count > 32000) return false;
  const double t_first = line.at(s_lo);
  const double t_last = line.at(s_lo + (count - 1) * step);
  const double t_min = std::min(t_first, t_last);
  const double t_max = std::max(t_first, t_last);
  const int extent = along_x ? image_.height() : image_.width();
  // Pixels u0 - 2 .. u1 + 2 inside the image, with a margin against rounding at the ends.
  if (!(t_min - h >= 1.5 + 1e-6) || !(t_max + h <= extent - 2.5 - 1e-6)) return false;
  const std::size_t base = stride * e;
  double* __restrict s = w_.s + base;
  double* __restrict t = w_.t + base;
  double* __restrict half = w_.half + base;
  double* __restrict sums = w_.sums + base;
  double* __restrict outside = w_.outside + base;
  std::int32_t* __restrict whole = w_.grey;
  std::int32_t* __restrict final = whole + stride;
  std::int32_t* __restrict first = whole + 2 * stride;
  std::int32_t* __restrict start = whole + 3 * stride;  // u0: the window's first pixel
  std::int32_t* __restrict end = whole + 4 * stride;    // u1: its last
  const double c0 = line.c0;
  const double c1 = line.c1;
  const double s_ref = line.s_ref;
  // With 2h a whole number m of pixels, a window covers u0 .. u0 + m with weights w0, 1, ..,
  // 1 - w0 (w0 = u0 + ½ + h - t): first - final, whole + final and w0 give its sum.
  const int whole_m = static_cast<int>(2.0 * h);
  bool packed = whole_m == 2.0 * h;
  int i0 = 0;
#if defined(__SSE2__)
  {
    // Two profiles at a time, with the scalar loop's operations in the same order.
    const __m128d vc0 = _mm_set1_pd(c0), vc1 = _mm_set1_pd(c1), vref = _mm_set1_pd(s_ref);
    const __m128d vh = _mm_set1_pd(h), vhalf = _mm_set1_pd(0.5);
    const __m128d dk = _mm_set1_pd(2.0 * step);
    const __m128i vm = _mm_set1_epi32(whole_m);
    __m128d k = _mm_setr_pd(s_lo, s_lo + step);
    __m128i same = _mm_set1_epi32(-1);
    for (; i0 + 2 <= count; i0 += 2) {
      const __m128d tk = _mm_add_pd(vc0, _mm_mul_pd(vc1, _mm_sub_pd(k, vref)));
      _mm_storeu_pd(s + i0, k);
      _mm_storeu_pd(t + i0, tk);
      const __m128i u0 = _mm_cvttpd_epi32(_mm_add_pd(_mm_sub_pd(tk, vh), vhalf));
      const __m128i u1 = _mm_cvttpd_epi32(_mm_add_pd(_mm_add_pd(tk, vh), vhalf));
      _mm_storel_epi64(reinterpret_cast<__m128i*>(start + i0), u0);
      _mm_storel_epi64(reinterpret_cast<__m128i*>(end + i0), u1);
      same = _mm_and_si128(same, _mm_cmpeq_epi32(_mm_sub_epi32(u1, u0), vm));
      k = _mm_add_pd(k, dk);
    }
    // Lanes 2, 3 of the comparisons are 0 == 0.
    packed = packed && (_mm_movemask_epi8(same) & 0xff) == 0xff;
  }
#endif
  for (int i = i0; i < count; ++i) {
    const double k = s_lo + i * step;
    const double tk = c0 + c1 * (k - s_ref);  // line.at(k)
    s[i] = k;
    t[i] = tk;
    // floor_int() of positive values (checked above): truncation.
    start[i] = static_cast<std::int32_t>(tk - h + 0.5);
    end[i] = static_cast<std::int32_t>(tk + h + 0.5);
    packed = packed && end[i] - start[i] == whole_m;
  }
  const std::ptrdiff_t across = along_x ? image_.stride() : 1;  // from pixel u to u + 1
  const std::ptrdiff_t along = along_x ? step : step * image_.stride();
  const std::uint8_t* origin = along_x ? image_.data() + s_lo : image_.row(s_lo);
  SideSums sides;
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
      columns(origin, across, i, j, u0, u1, t, first, whole, final, sides);
      i = j;
    }
  } else {
    // Profile by profile; the common window of four steps (5 pixels) written out, with the
    // offsets across the edge held in registers.
    int i = 0;
    if (packed && whole_m == 4) {
      const std::ptrdiff_t o1 = across, o2 = 2 * across, o3 = 3 * across, o4 = 4 * across;
      const std::ptrdiff_t o5 = 5 * across, o6 = 6 * across;
      const std::uint8_t* q = origin;
      for (; i < count; ++i, q += along) {
        const std::uint8_t* p = q + start[i] * across;
        first[i] = p[0];
        final[i] = p[o4];
        whole[i] = p[o1] + p[o2] + p[o3];
        const double w0 = start[i] + 0.5 + h - t[i];
        sides.add_pairs(i, p[-o1] + p[-o2], p[o5] + p[o6]);
        sides.add_parts(i, region_part(p[0], p[-o2], w0), region_part(p[o4], p[o6], 1.0 - w0));
      }
    }
    for (; i < count; ++i) {
      const int u0 = start[i];
      const int width = end[i] - u0;
      const std::uint8_t* p = origin + i * along + u0 * across;
      first[i] = p[0];
      final[i] = p[width * across];
      int w = 0;
      if (width == 4) {
        w = p[across] + p[2 * across] + p[3 * across];
      } else {
        for (int u = 1; u < width; ++u) w += p[u * across];
      }
      whole[i] = w;
      const double w0 = u0 + 0.5 - (t[i] - h);
      const double w1 = std::clamp(t[i] + h - (end[i] - 0.5), 0.0, 1.0);
      const int far_low = p[-2 * across];
      const int far_high = p[(width + 2) * across];
      sides.add_pairs(i, p[-across] + far_low, p[(width + 1) * across] + far_high);
      sides.add_parts(i, region_part(p[0], far_low, w0), region_part(final[i], far_high, w1));
    }
  }
  packed_[e] = packed;
  if (packed) {
    // outside: first - final; sums: whole + final; half: u0 + ½ + h.
    int q = 0;
#if defined(__SSE2__)
    const __m128d bias = _mm_set1_pd(0.5 + h);
    for (; q + 2 <= count; q += 2) {
      const auto load = [q](const std::int32_t* p) {
        return _mm_loadl_epi64(reinterpret_cast<const __m128i*>(p + q));
      };
      const __m128i fi = load(first), fo = load(final), wh = load(whole), st = load(start);
      _mm_storeu_pd(outside + q, _mm_cvtepi32_pd(_mm_sub_epi32(fi, fo)));
      _mm_storeu_pd(sums + q, _mm_cvtepi32_pd(_mm_add_epi32(wh, fo)));
      _mm_storeu_pd(half + q, _mm_add_pd(_mm_cvtepi32_pd(st), bias));
    }
#endif
    for (; q < count; ++q) {
      outside[q] = first[q] - final[q];
      sums[q] = whole[q] + final[q];
      half[q] = start[q] + 0.5 + h;
    }
  } else {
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
      half[q] = h;
      outside[q] = 0.0;
    }
  }
  side_level_sums(e, count, s_lo, step, sides, sub_sums, fea_sums);
  n = static_cast<std::size_t>(count);
  return true;
}

void EdgePass::columns(const std::uint8_t* origin, std::ptrdiff_t across, int i, int j, int u0,
                       int u1, const double* __restrict t, std::int32_t* __restrict first,
                       std::int32_t* __restrict whole, std::int32_t* __restrict final,
                       SideSums& sides) const noexcept {
  const auto row = [&](int u) { return origin + u * across; };
  const std::uint8_t* b1 = row(u0 - 1);
  const std::uint8_t* b2 = row(u0 - 2);
  const std::uint8_t* a1 = row(u1 + 1);
  const std::uint8_t* a2 = row(u1 + 2);
  // The end pixels' weights in column q's window (as the sums of inner_edge() have them).
  const auto w_first = [&](int q) { return u0 + 0.5 - (t[q] - h_); };
  const auto w_final = [&](int q) { return std::clamp(t[q] + h_ - (u1 - 0.5), 0.0, 1.0); };
  int q = i;
#if defined(__SSE2__)
  if (u1 - u0 <= 129) {  // 16-bit lanes hold the inner sum
    const __m128i zero = _mm_setzero_si128();
    const auto load = [&](int u, int c) {
      return _mm_loadu_si128(reinterpret_cast<const __m128i*>(row(u) + c));
    };
    const auto store32 = [](std::int32_t* p, __m128i lo16, __m128i hi16) {
      const __m128i z = _mm_setzero_si128();
      _mm_storeu_si128(reinterpret_cast<__m128i*>(p), _mm_unpacklo_epi16(lo16, z));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(p + 4), _mm_unpackhi_epi16(lo16, z));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(p + 8), _mm_unpacklo_epi16(hi16, z));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(p + 12), _mm_unpackhi_epi16(hi16, z));
    };
    // Column indices in 16-bit lanes (count <= 32000, checked by the caller).
    LevelPairLanes pairs(i, sides);
    for (; q + 16 <= j; q += 16) {
      const __m128i r0 = load(u0, q);
      const __m128i r1 = load(u1, q);
      __m128i w_lo = zero, w_hi = zero;
      for (int u = u0 + 1; u < u1; ++u) {
        const __m128i r = load(u, q);
        w_lo = _mm_add_epi16(w_lo, _mm_unpacklo_epi8(r, zero));
        w_hi = _mm_add_epi16(w_hi, _mm_unpackhi_epi8(r, zero));
      }
      store32(first + q, _mm_unpacklo_epi8(r0, zero), _mm_unpackhi_epi8(r0, zero));
      store32(final + q, _mm_unpacklo_epi8(r1, zero), _mm_unpackhi_epi8(r1, zero));
      store32(whole + q, w_lo, w_hi);
      pairs.add(load(u0 - 1, q), load(u0 - 2, q), load(u1 + 1, q), load(u1 + 2, q));
    }
    pairs.flush();
    // The level regions' fractional parts of those columns.
    for (int c = i; c < q; ++c) {
      sides.add_parts(c, region_part(first[c], b2[c], w_first(c)),
                      region_part(final[c], a2[c], w_final(c)));
    }
  }
#endif
  const std::uint8_t* r0 = row(u0);
  const std::uint8_t* r1 = row(u1);
  for (; q < j; ++q) {
    first[q] = r0[q];
    final[q] = r1[q];
    std::int32_t w = 0;
    for (int u = u0 + 1; u < u1; ++u) w += row(u)[q];
    whole[q] = w;
    sides.add_pairs(q, b1[q] + b2[q], a1[q] + a2[q]);
    sides.add_parts(q, region_part(r0[q], b2[q], w_first(q)),
                    region_part(r1[q], a2[q], w_final(q)));
  }
}

LineSums EdgePass::packed_positions(std::size_t e, std::size_t n, const LevelSums::Line& b,
                                    const LevelSums::Line& f, double gain) noexcept {
  using V2 = double __attribute__((vector_size(16)));
  const std::size_t base = w_.stride * e;
  const double* __restrict s = w_.s + base;
  double* __restrict t = w_.t + base;
  const double* __restrict bias = w_.half + base;
  const double* __restrict g0 = w_.outside + base;
  const double* __restrict g1 = w_.sums + base;
  // t' = t + sign·(inside - h·(b + f)) / (f - b), inside = g1 + w0·g0, w0 = bias - t; the
  // levels are linear in s.
  const double sign = kFeatureAfter[e] ? -1.0 : 1.0;
  const double h = h_;
  // b + f = p0 + p1·s, sign·(f - b) = q0 + q1·s.
  const double p1 = b.slope + f.slope;
  const double p0 = b.mean_v + f.mean_v - b.slope * b.mean_s - f.slope * f.mean_s;
  const double q1 = sign * (f.slope - b.slope);
  const double q0 = sign * ((f.mean_v - f.slope * f.mean_s) - (b.mean_v - b.slope * b.mean_s));
  const double s0 = s[0];
  const double t0 = t[0];
  const V2 hp0 = {h * p0, h * p0}, hp1 = {h * p1, h * p1};
  const V2 vq0 = {q0, q0}, vq1 = {q1, q1};
  const V2 vs0 = {s0, s0}, vt0 = {t0, t0};
  const V2 vk = {gain, gain}, one = {1.0, 1.0}, half = {0.5, 0.5};
  V2 ds = {}, dss = {}, dt = {}, dst = {};
  const auto load = [](const double* p) {
    V2 v;
    __builtin_memcpy(&v, p, sizeof v);
    return v;
  };
  std::size_t i = 0;
  for (; i + 2 <= n; i += 2) {
    const V2 sv = load(s + i);
    const V2 tv = load(t + i);
    const V2 w0 = load(bias + i) - tv;
    const V2 inside = load(g1 + i) + w0 * load(g0 + i);
    const V2 num = inside - (hp0 + hp1 * sv);
    const V2 den = vq0 + vq1 * sv;
    // Less the pixel locking K·g(w0) (pixel_locking.hpp; gain 0: none).
    const V2 tp = tv + num / den - vk * ((w0 - half) * w0 * (one - w0));
    __builtin_memcpy(t + i, &tp, sizeof tp);
    const V2 x = sv - vs0;
    const V2 y = tp - vt0;
    ds += x;
    dss += x * x;
    dt += y;
    dst += x * y;
  }
  LineSums out{static_cast<double>(n),
               ds[0] + ds[1],
               dss[0] + dss[1],
               dt[0] + dt[1],
               dst[0] + dst[1],
               s0,
               t0};
  for (; i < n; ++i) {
    const double w0 = bias[i] - t[i];
    const double inside = g1[i] + w0 * g0[i];
    const double num = inside - (h * p0 + h * p1 * s[i]);
    const double den = q0 + q1 * s[i];
    t[i] = t[i] + num / den - gain * PixelLocking::shape(w0);
    const double x = s[i] - s0;
    const double y = t[i] - t0;
    out.s += x;
    out.ss += x * x;
    out.t += y;
    out.st += x * y;
  }
  return out;
}

namespace {

// A gap's range of pixels beyond an edge: j = -near .. into it, near = ceil(h) + 1 (at most 9),
// to kFar at the farthest.
constexpr int kFar = 24;
int gap_near(double h) noexcept { return static_cast<int>(std::ceil(h)) + 1; }

// Pixel j of a profile beyond the edge at `edge` (towards `away`), -1 outside the image.
int gap_pixel(const PixelLine& p, int edge, int away, int j) noexcept {
  const int u = edge + away * j;
  return u < p.first || u > p.last ? -1 : static_cast<int>(p.origin[u * p.step]);
}

// The light missing at pixel j of grey v, in units of the contrast: the level from the feature's,
// `near_level`, at the range's start to the neighbour's at its end, linearly, less v.
double missing_light(const Gap& gap, double near_level, int near, int j, double v) noexcept {
  const double level =
      near_level + (gap.far_level - near_level) * (j + near) / static_cast<double>(gap.last + near);
  return (level - v) / gap.contrast;
}

}  // namespace

bool EdgePass::measure_gap(std::size_t e, const EdgeLine& line, std::size_t n,
                           const LevelSums::Line& f_line, Gap& gap) const noexcept {
  if (!(h_ >= 0.5 && h_ <= 8.0)) return false;  // a window beyond the detector's bounds
  const int near = gap_near(h_);
  const int away = kFeatureAfter[e] ? -1 : 1;  // from the feature into the gap
  const double* s = w_.s + w_.stride * e;
  // The edge's mean profile, j = -near .. kFar.
  std::array<double, kFar + 10> mean{};
  std::array<int, kFar + 10> count{};
  for (std::size_t k = 0; k < n; ++k) {
    const int at = static_cast<int>(s[k]);
    const PixelLine p = profile(image_, kAlongX[e], at);
    const int edge = floor_int(line.at(at) + 0.5);
    for (int j = -near; j <= kFar; ++j) {
      const int v = gap_pixel(p, edge, away, j);
      if (v < 0) break;
      mean[static_cast<std::size_t>(j + near)] += v;
      ++count[static_cast<std::size_t>(j + near)];
    }
  }
  const double feature = f_line.at(0.5 * (s[0] + s[n - 1]));
  for (std::size_t i = 0; i < mean.size(); ++i) {
    if (count[i] > 0) mean[i] /= count[i];
  }
  // The gap's deepest pixel, then the neighbour's edge: where the mean profile comes back over
  // the middle between the deepest and the feature level (the first gap only: the walk stops
  // there); the range ends 3 px beyond it.
  const auto depth = [&](std::size_t i) { return std::abs(feature - mean[i]); };
  const auto covered = [&](std::size_t i) {
    return i < mean.size() && count[i] * 2 >= static_cast<int>(n);
  };
  std::size_t deepest = static_cast<std::size_t>(near);
  std::size_t back = deepest;
  while (covered(back + 1) && !(depth(back) <= 0.5 * depth(deepest) && back > deepest)) {
    ++back;
    if (depth(back) > depth(deepest)) deepest = back;
  }
  gap.deepest_level = mean[deepest];
  gap.contrast = feature - mean[deepest];  // signed: the feature brighter, positive
  if (!(std::abs(gap.contrast) >= 4.0)) return false;
  if (!(depth(back) <= 0.5 * depth(deepest) && back > deepest)) return false;  // no neighbour
  gap.last = static_cast<int>(back) - near + 3;
  if (gap.last > kFar) return false;
  // The neighbour's level: the range's last two pixels on average.
  gap.far_level = 0.5 * (mean[static_cast<std::size_t>(gap.last + near)] +
                         mean[static_cast<std::size_t>(gap.last + near - 1)]);
  gap.width_px = 0.0;
  for (int j = -near; j <= gap.last; ++j) {
    gap.width_px += missing_light(gap, feature, near, j, mean[static_cast<std::size_t>(j + near)]);
  }
  return true;
}

std::size_t EdgePass::gap_positions(std::size_t e, const EdgeLine& line, std::size_t n,
                                    const LevelSums::Line& f_line, const Gap& gap) noexcept {
  const int near = gap_near(h_);
  const int away = kFeatureAfter[e] ? -1 : 1;
  double* s = w_.s + w_.stride * e;
  double* t = w_.t + w_.stride * e;
  // Each profile's missing light: its sum is the gap's width and its first moment the width
  // times the gap's middle; the edge lies half the width from the middle. The positions written
  // over the list of profiles never pass the profile read next (kept <= k).
  std::size_t kept = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const int at = static_cast<int>(s[k]);
    const PixelLine p = profile(image_, kAlongX[e], at);
    const int edge = floor_int(line.at(at) + 0.5);
    const double f0 = f_line.at(at);
    double m0 = 0.0, m1 = 0.0;
    bool inside = true;
    for (int j = -near; j <= gap.last && inside; ++j) {
      const int v = gap_pixel(p, edge, away, j);
      inside = v >= 0;
      const double m = missing_light(gap, f0, near, j, v);
      m0 += m;
      m1 += j * m;
    }
    if (!inside || !(m0 > 0.1)) continue;
    s[kept] = at;
    t[kept++] = edge + away * (m1 / m0 - 0.5 * m0);
  }
  return kept;
}

bool EdgePass::general_positions(std::size_t e, std::size_t n, const LevelSums::Line& b_line,
                                 const LevelSums::Line& f_line, const Levels* fallback) noexcept {
  const std::size_t base = w_.stride * e;
  const double* s = w_.s + base;
  double* t = w_.t + base;
  const double* sums = w_.sums + base;
  const double* outside = w_.outside + base;
  const double* half = w_.half + base;
  for (std::size_t i = 0; i < n; ++i) {
    double b = b_line.at(s[i]);
    double f = f_line.at(s[i]);
    if (std::abs(f - b) < 1.0) {
      if (fallback == nullptr) return false;
      b = fallback->substrate;
      f = fallback->feature;
    }
    const WindowSum sum{sums[i], 0.0, outside[i]};
    t[i] = area_edge_position(sum, t[i] - half[i], t[i] + half[i], b, f, kFeatureAfter[e]);
  }
  return true;
}

}  // namespace kiloservo::detect::pass
