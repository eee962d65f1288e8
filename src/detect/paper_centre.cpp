// SPDX-License-Identifier: MIT
#include "kiloservo/detect/paper_centre.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "kiloservo/detect/subpixel_edge.hpp"

namespace kiloservo::detect {
namespace {

// The sub-pixel row of the strongest vertical gradient in column x near `row` (± 2 rows): the
// gradient norm |l(j+1) - l(j-1)| / 2 (the symmetric derivative), its maximum refined by the
// parabola. The norms are kept as integers |l(j+1) - l(j-1)|: halving every sample scales the
// parabola's numerator and denominator alike, so the vertex and the maximum are the same.
double edge_row(ConstGrayView image, int x, int row) noexcept {
  const std::ptrdiff_t stride = image.stride();
  if (row >= 4 && row + 4 < image.height()) {
    // Rows row - 4 .. row + 4 inside the image: the scanned rows row - 2 .. row + 2 and their
    // neighbours' norms from nine pixels read at once, without the range checks below.
    const std::uint8_t* c = image.data() + x + (row - 4) * stride;
    int g[9];
    for (int r = 0; r < 9; ++r) g[r] = c[r * stride];
    int n[7];  // n[j + 1]: the norm at row - 2 + j, j = -1 .. 5
    for (int j = 0; j < 7; ++j) n[j] = std::abs(g[j + 2] - g[j]);
    int best = 1;
    for (int j = 2; j <= 5; ++j) {
      if (n[j] > n[best]) best = j;
    }
    return (row - 3 + best) +
           parabola_peak_offset(0.5 * n[best - 1], 0.5 * n[best], 0.5 * n[best + 1]);
  }
  const int lo = std::max(row - 2, 1);
  const int hi = std::min(row + 2, image.height() - 2);
  if (lo > hi) return row;
  // Rows lo - 1 .. hi + 1 (at most 7), read once.
  int grey[7];
  const std::uint8_t* p = image.data() + x + (lo - 1) * stride;
  const int rows = hi - lo + 3;
  for (int r = 0; r < rows; ++r, p += stride) grey[r] = *p;
  int norms[5];
  int best = 0;
  int best_norm = -1;
  for (int j = 0; j <= hi - lo; ++j) {
    norms[j] = std::abs(grey[j + 2] - grey[j]);
    if (norms[j] > best_norm) {
      best_norm = norms[j];
      best = j;
    }
  }
  const int best_row = lo + best;
  if (best_row - 1 < 1 || best_row + 1 > image.height() - 2) return best_row;
  // The neighbours' norms: inside the scanned range, or one row beyond it (still inside the
  // image, checked above).
  const auto norm_at = [&](int j) {
    if (j >= 0 && j <= hi - lo) return norms[j];
    const std::uint8_t* c = image.data() + x;
    const int row_j = lo + j;
    return std::abs(static_cast<int>(c[(row_j + 1) * stride]) -
                    static_cast<int>(c[(row_j - 1) * stride]));
  };
  return best_row +
         parabola_peak_offset(0.5 * norm_at(best - 1), 0.5 * best_norm, 0.5 * norm_at(best + 1));
}

// The average over columns hx - 1, hx, hx + 1.
double averaged_edge_row(ConstGrayView image, int hx, int row) noexcept {
#if defined(__SSE2__)
  if (hx >= 1 && hx + 2 < image.width() && row >= 4 && row + 4 < image.height()) {
    // edge_row()'s fast path for the three columns at once: columns hx - 1 .. hx + 2 of rows
    // row - 4 .. row + 4 as 16-bit lanes, the norms |a - b| = max - min, then each column's
    // maximum and parabola as there.
    const std::ptrdiff_t stride = image.stride();
    const std::uint8_t* c = image.data() + (hx - 1) + (row - 4) * stride;
    const __m128i zero = _mm_setzero_si128();
    __m128i g[9];
    for (int r = 0; r < 9; ++r) {
      std::int32_t four;
      std::memcpy(&four, c + r * stride, sizeof four);
      g[r] = _mm_unpacklo_epi8(_mm_cvtsi32_si128(four), zero);
    }
    alignas(16) std::int16_t n[7][8];
    for (int j = 0; j < 7; ++j) {
      const __m128i norm =
          _mm_sub_epi16(_mm_max_epi16(g[j + 2], g[j]), _mm_min_epi16(g[j + 2], g[j]));
      _mm_store_si128(reinterpret_cast<__m128i*>(n[j]), norm);
    }
    double sum = 0.0;
    for (int l = 0; l < 3; ++l) {
      int best = 1;
      for (int j = 2; j <= 5; ++j) {
        if (n[j][l] > n[best][l]) best = j;
      }
      sum += (row - 3 + best) +
             parabola_peak_offset(0.5 * n[best - 1][l], 0.5 * n[best][l], 0.5 * n[best + 1][l]);
    }
    return sum / 3;
  }
#endif
  double sum = 0.0;
  int n = 0;
  for (int x = hx - 1; x <= hx + 1; ++x) {
    if (x < 0 || x >= image.width()) continue;
    sum += edge_row(image, x, row);
    ++n;
  }
  return n > 0 ? sum / n : row;
}

}  // namespace

PaperCentre paper_centre(ConstGrayView image, const Box& box) noexcept {
  PaperCentre result;
  if (image.height() < 3 || box.width < 1 || box.height < 1) return result;
  const int hx1 = box.x + static_cast<int>(0.2 * box.width);
  const int hx2 = box.x + static_cast<int>(0.8 * box.width);
  // The edge lies between the box's first (last) row and the row outside it: the strongest
  // symmetric gradient is on one of them.
  const int top_row = box.y;
  const int bottom_row = box.y + box.height - 1;
  const Vec2 top1{static_cast<double>(hx1), averaged_edge_row(image, hx1, top_row)};
  const Vec2 top2{static_cast<double>(hx2), averaged_edge_row(image, hx2, top_row)};
  const Vec2 bottom1{static_cast<double>(hx1), averaged_edge_row(image, hx1, bottom_row)};
  const Vec2 bottom2{static_cast<double>(hx2), averaged_edge_row(image, hx2, bottom_row)};
  result.points_px = {top1, top2, bottom1, bottom2};
  // Diagonals top1 → bottom2 and top2 → bottom1.
  const Vec2 d1 = bottom2 - top1;
  const Vec2 d2 = bottom1 - top2;
  const double denominator = cross(d1, d2);
  if (std::abs(denominator) < 1e-12) return result;
  const double t = cross(top2 - top1, d2) / denominator;
  result.centre_px = top1 + t * d1;
  result.valid = true;
  return result;
}

}  // namespace kiloservo::detect
