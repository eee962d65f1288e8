// SPDX-License-Identifier: MIT
#include "kiloservo/detect/labelling.hpp"

#include <algorithm>
#include <bit>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define KILOSERVO_ROW_MASK_AVX2 1
#endif

namespace kiloservo::detect {
namespace {

std::int32_t find_root(std::int32_t* parent, std::int32_t i) noexcept {
  if (parent[parent[i]] == parent[i]) return parent[i];  // a root or a root's child: most runs
  std::int32_t root = i;
  while (parent[root] != root) root = parent[root];
  while (parent[i] != root) {  // path compression
    const std::int32_t next = parent[i];
    parent[i] = root;
    i = next;
  }
  return root;
}

// The row's foreground as a bit set (bit x of word x / 64; bits beyond the width are 0). Where the
// target has SSE2, 16 pixels per vector compare, each word assembled in a register and stored
// once (a row narrower than 16 px, or a target without SSE2, goes pixel by pixel).
void row_mask(const std::uint8_t* row, int width, int threshold, bool above,
              std::uint64_t* bits) noexcept {
  const int words = (width + 63) / 64;
#if defined(__SSE2__)
  if (width >= 16) {
    const __m128i bias = _mm_set1_epi8(static_cast<char>(0x80));
    const __m128i t = _mm_set1_epi8(static_cast<char>(threshold ^ 0x80));
    const auto above_mask = [&](const std::uint8_t* p) {  // bit j: p[j] > threshold
      const __m128i v = _mm_xor_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)), bias);
      return static_cast<std::uint64_t>(
          static_cast<unsigned>(_mm_movemask_epi8(_mm_cmpgt_epi8(v, t))));
    };
    const int full = width >> 6;  // words of 64 pixels inside the row
    for (int w = 0; w < full; ++w) {
      const std::uint8_t* p = row + (w << 6);
      std::uint64_t m = above_mask(p) | above_mask(p + 16) << 16 | above_mask(p + 32) << 32 |
                        above_mask(p + 48) << 48;
      bits[w] = above ? m : ~m;
    }
    for (int w = full; w < words; ++w) {
      std::uint64_t m = 0;
      const int x0 = w << 6;
      for (int c = 0; c < 4; ++c) {
        const int x = x0 + 16 * c;
        if (x + 16 <= width) {
          m |= above_mask(row + x) << (16 * c);
        } else if (x < width) {
          // The last partial block: the 16 pixels ending at the row's end, shifted into place.
          m |= (above_mask(row + width - 16) >> (x + 16 - width)) << (16 * c);
        }
      }
      if (!above) {
        const int valid = std::min(width - x0, 64);
        m = ~m & (valid == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << valid) - 1);
      }
      bits[w] = m;
    }
    return;
  }
#endif
  std::memset(bits, 0, static_cast<std::size_t>(words) * sizeof(std::uint64_t));
  for (int x = 0; x < width; ++x) {
    const bool fg = above ? row[x] > threshold : row[x] <= threshold;
    if (fg) bits[x >> 6] |= std::uint64_t{1} << (x & 63);
  }
}

// row_mask() with a threshold per pixel.
void row_mask_varying(const std::uint8_t* row, const std::uint8_t* thresholds, int width,
                      bool above, std::uint64_t* bits) noexcept {
  const int words = (width + 63) / 64;
  std::memset(bits, 0, static_cast<std::size_t>(words) * sizeof(std::uint64_t));
  int x = 0;
#if defined(__SSE2__)
  const __m128i bias = _mm_set1_epi8(static_cast<char>(0x80));
  const auto load = [&bias](const std::uint8_t* p) {
    return _mm_xor_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)), bias);
  };
  for (; x + 16 <= width; x += 16) {
    const auto m = static_cast<std::uint64_t>(static_cast<unsigned>(
        _mm_movemask_epi8(_mm_cmpgt_epi8(load(row + x), load(thresholds + x)))));
    bits[x >> 6] |= (above ? m : ~m & 0xffffu) << (x & 63);
  }
#endif
  for (; x < width; ++x) {
    const bool fg = above ? row[x] > thresholds[x] : row[x] <= thresholds[x];
    if (fg) bits[x >> 6] |= std::uint64_t{1} << (x & 63);
  }
}

#if defined(KILOSERVO_ROW_MASK_AVX2)
// Bit j: p[j] > threshold, for 32 pixels (t: the threshold with its sign bit flipped).
__attribute__((target("avx2"))) inline std::uint64_t above_mask_avx2(const std::uint8_t* p,
                                                                     __m256i t) noexcept {
  const __m256i v = _mm256_xor_si256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)),
                                     _mm256_set1_epi8(static_cast<char>(0x80)));
  return static_cast<std::uint32_t>(_mm256_movemask_epi8(_mm256_cmpgt_epi8(v, t)));
}

// row_mask() with 32 pixels per AVX2 compare, for the CPUs that have it (chosen at run time: the
// library itself targets plain x86-64). Rows narrower than 64 px go to row_mask().
__attribute__((target("avx2"))) void row_mask_avx2(const std::uint8_t* row, int width,
                                                   int threshold, bool above,
                                                   std::uint64_t* bits) noexcept {
  if (width < 64) {
    row_mask(row, width, threshold, above, bits);
    return;
  }
  const __m256i t = _mm256_set1_epi8(static_cast<char>(threshold ^ 0x80));
  const std::uint64_t flip = above ? 0 : ~std::uint64_t{0};
  const auto word = [ t, flip ](const std::uint8_t* p) __attribute__((target("avx2"))) {
    return (above_mask_avx2(p, t) | above_mask_avx2(p + 32, t) << 32) ^ flip;
  };
  const int full = width >> 6;
  for (int w = 0; w < full; ++w) bits[w] = word(row + (w << 6));
  // The last partial word: the 64 pixels ending at the row's end, shifted into place.
  if (const int rest = width & 63; rest != 0) bits[full] = word(row + width - 64) >> (64 - rest);
}
#endif

using RowMask = void (*)(const std::uint8_t*, int, int, bool, std::uint64_t*) noexcept;

RowMask choose_row_mask() noexcept {
#if defined(KILOSERVO_ROW_MASK_AVX2)
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2")) return row_mask_avx2;
#endif
  return row_mask;
}

const RowMask kRowMask = choose_row_mask();

// Appends the runs of set bits, from the transitions between neighbouring pixels; returns the new
// run count.
std::size_t row_runs(const std::uint64_t* bits, int width, int y, auto* runs,
                     std::size_t count) noexcept {
  const int words = (width + 63) / 64;
  std::uint64_t carry = 0;  // the previous word's last pixel
  int x0 = 0;
  for (int w = 0; w < words; ++w) {
    const std::uint64_t word = bits[w];
    std::uint64_t change = word ^ ((word << 1) | carry);
    carry = word >> 63;
    while (change != 0) {
      const int x = (w << 6) + std::countr_zero(change);
      change &= change - 1;
      // The bit at a transition is set where a run starts (bits beyond the width are 0).
      if (((word >> (x & 63)) & 1u) != 0) {
        x0 = x;
      } else {
        runs[count++] = {x0, x - 1, y};
      }
    }
  }
  if (carry != 0) runs[count++] = {x0, width - 1, y};
  return count;
}

}  // namespace

LabellingWorkspace::LabellingWorkspace(int max_width, int max_height, int max_blobs)
    : max_width_(max_width), max_height_(max_height) {
  const std::size_t max_runs = static_cast<std::size_t>(std::max(max_height, 0)) *
                               (static_cast<std::size_t>(std::max(max_width, 0)) + 1) / 2;
  runs_.resize(max_runs);
  parent_.resize(max_runs);
  label_.resize(max_runs);
  bits_.resize(2 * (static_cast<std::size_t>(std::max(max_width, 0)) / 64 + 1));
  thresholds_.resize(static_cast<std::size_t>(std::max(max_width, 0)));
  blobs_.resize(static_cast<std::size_t>(std::max(max_blobs, 0)));
  sides_.resize(blobs_.size());
}

template <class RowMaskOf>
LabelStatus label_rows(ConstGrayView image, LabellingWorkspace& ws, RowMaskOf mask) noexcept {
  ws.blob_count_ = 0;
  ws.dropped_ = 0;
  if (image.width() > ws.max_width_ || image.height() > ws.max_height_) {
    return LabelStatus::image_too_large;
  }
  if (image.empty()) return LabelStatus::ok;
  auto* runs = ws.runs_.data();
  std::int32_t* parent = ws.parent_.data();
  std::size_t count = 0;
  std::size_t prev_begin = 0;
  std::size_t prev_end = 0;
  const auto words = static_cast<std::size_t>((image.width() + 63) / 64);
  std::uint64_t* bits = ws.bits_.data();               // this row's mask
  std::uint64_t* prev_bits = ws.bits_.data() + words;  // the row above's
  for (int y = 0; y < image.height(); ++y) {
    const std::size_t begin = count;
    mask(y, bits);
    if (y > 0 && std::equal(bits, bits + words, prev_bits)) {
      // The row above's runs again (the inside of rectangles): each touches the one above it
      // and no other (neighbouring runs are a pixel apart at least), so it joins that one's blob.
      for (std::size_t k = prev_begin; k < prev_end; ++k) {
        runs[count] = {runs[k].x0, runs[k].x1, y};
        parent[count++] = find_root(parent, static_cast<std::int32_t>(k));
      }
      prev_begin = begin;
      prev_end = count;
      continue;
    }
    std::swap(bits, prev_bits);
    count = row_runs(prev_bits, image.width(), y, runs, count);
    std::size_t j = prev_begin;
    for (std::size_t i = begin; i < count; ++i) {
      const int a = runs[i].x0 - 1;
      const int b = runs[i].x1 + 1;
      while (j < prev_end && runs[j].x1 < a) ++j;
      // The first run above that touches this one gives its root; any further ones are merged.
      std::int32_t root = static_cast<std::int32_t>(i);
      for (std::size_t k = j; k < prev_end && runs[k].x0 <= b; ++k) {
        const std::int32_t rk = find_root(parent, static_cast<std::int32_t>(k));
        if (root == static_cast<std::int32_t>(i)) {
          root = rk;
        } else if (rk != root) {
          // The earlier run is the root, so a blob's root is its first run.
          if (rk < root) {
            parent[root] = rk;
            root = rk;
          } else {
            parent[rk] = root;
          }
        }
      }
      parent[i] = root;
    }
    prev_begin = begin;
    prev_end = count;
  }
  // Roots come before their members (a run's parent has a smaller index), so one pass in order
  // points every run at its root, numbers the blobs and accumulates them.
  std::int32_t* label = ws.label_.data();
  const int last_row = image.height() - 1;
  const int last_column = image.width() - 1;
  for (std::size_t i = 0; i < count; ++i) {
    const std::int32_t up = parent[i];
    const auto& run = runs[i];
    if (static_cast<std::size_t>(up) == i) {
      if (ws.blob_count_ == ws.blobs_.size()) {
        ++ws.dropped_;
        label[i] = -1;
        continue;
      }
      label[i] = static_cast<std::int32_t>(ws.blob_count_);
      ws.sides_[ws.blob_count_] = {-2, 0, -2, 0};
      // While accumulating, box.width/height hold the exclusive right/bottom bounds.
      ws.blobs_[ws.blob_count_++] = {{run.x0, run.y, run.x1 + 1, run.y + 1}, 0, 0};
    } else {
      const std::int32_t root = parent[up];  // up's parent is its root already
      parent[i] = root;
      label[i] = label[root];
      if (label[i] < 0) continue;
    }
    const auto b = static_cast<std::size_t>(label[i]);
    Blob& blob = ws.blobs_[b];
    blob.box.x = std::min(blob.box.x, run.x0);
    blob.box.width = std::max(blob.box.width, run.x1 + 1);
    blob.box.height = run.y + 1;  // runs come row by row
    blob.area_px += run.x1 - run.x0 + 1;
    // Along the first and last rows a run is a line of border pixels; along the first and last
    // columns, the rows in a row are (a blob has one run at each column per row).
    if (run.y == 0 || run.y == last_row) [[unlikely]] {
      blob.border_px = std::max(blob.border_px, run.x1 - run.x0 + 1);
    }
    if (run.x0 == 0 || run.x1 == last_column) [[unlikely]] {
      LabellingWorkspace::Sides& sides = ws.sides_[b];
      const auto extend = [&blob, &run](int& row, int& px) {
        px = row == run.y - 1 ? px + 1 : 1;
        row = run.y;
        blob.border_px = std::max(blob.border_px, px);
      };
      if (run.x0 == 0) extend(sides.left_row, sides.left_px);
      if (run.x1 == last_column) extend(sides.right_row, sides.right_px);
    }
  }
  for (std::size_t b = 0; b < ws.blob_count_; ++b) {
    Box& box = ws.blobs_[b].box;
    box.width -= box.x;
    box.height -= box.y;
  }
  return ws.dropped_ == 0 ? LabelStatus::ok : LabelStatus::too_many_blobs;
}

LabelStatus label_blobs(ConstGrayView image, int threshold, Polarity polarity,
                        LabellingWorkspace& ws) noexcept {
  const bool above = polarity != Polarity::dark;
  return label_rows(image, ws, [&](int y, std::uint64_t* bits) {
    kRowMask(image.row(y), image.width(), threshold, above, bits);
  });
}

LabelStatus label_blobs(ConstGrayView image, const RowThresholds& thresholds, Polarity polarity,
                        LabellingWorkspace& ws) noexcept {
  const bool above = polarity != Polarity::dark;
  std::uint8_t* row_thresholds = ws.thresholds_.data();
  return label_rows(image, ws, [&](int y, std::uint64_t* bits) {
    thresholds.fill(y, row_thresholds);
    row_mask_varying(image.row(y), row_thresholds, image.width(), above, bits);
  });
}

}  // namespace kiloservo::detect
