// SPDX-License-Identifier: MIT
#include "kiloservo/detect/labelling.hpp"

#include <algorithm>
#include <bit>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace kiloservo::detect {
namespace {

std::int32_t find_root(std::int32_t* parent, std::int32_t i) noexcept {
  std::int32_t root = i;
  while (parent[root] != root) root = parent[root];
  while (parent[i] != root) {  // path compression
    const std::int32_t next = parent[i];
    parent[i] = root;
    i = next;
  }
  return root;
}

// The row's foreground as a bit set (bit x of word x / 64), 16 pixels per vector compare where
// the target has SSE2, pixel by pixel elsewhere.
void row_mask(const std::uint8_t* row, int width, int threshold, bool above,
              std::uint64_t* bits) noexcept {
  const int words = (width + 63) / 64;
  std::memset(bits, 0, static_cast<std::size_t>(words) * sizeof(std::uint64_t));
  int x = 0;
#if defined(__SSE2__)
  const __m128i bias = _mm_set1_epi8(static_cast<char>(0x80));
  const __m128i t = _mm_set1_epi8(static_cast<char>(threshold ^ 0x80));
  for (; x + 16 <= width; x += 16) {
    const __m128i v =
        _mm_xor_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row + x)), bias);
    auto m = static_cast<std::uint64_t>(_mm_movemask_epi8(_mm_cmpgt_epi8(v, t)));  // g > threshold
    if (!above) m = ~m & 0xffffu;
    bits[x >> 6] |= m << (x & 63);
  }
#endif
  for (; x < width; ++x) {
    const bool fg = above ? row[x] > threshold : row[x] <= threshold;
    if (fg) bits[x >> 6] |= std::uint64_t{1} << (x & 63);
  }
}

// Appends the runs of set bits; returns the new run count.
std::size_t row_runs(const std::uint64_t* bits, int width, int y, auto* runs,
                     std::size_t count) noexcept {
  int x = 0;
  int x0 = 0;
  bool inside = false;
  while (x < width) {
    const int w = x >> 6;
    std::uint64_t word = inside ? ~bits[w] : bits[w];
    word &= ~std::uint64_t{0} << (x & 63);
    if (word == 0) {
      x = (w + 1) << 6;
      continue;
    }
    const int next = (w << 6) + std::countr_zero(word);
    if (next >= width) break;
    if (inside) runs[count++] = {x0, next - 1, y};
    x0 = next;
    inside = !inside;
    x = next;
  }
  if (inside) runs[count++] = {x0, width - 1, y};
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
  bits_.resize(static_cast<std::size_t>(std::max(max_width, 0)) / 64 + 1);
  blobs_.resize(static_cast<std::size_t>(std::max(max_blobs, 0)));
}

LabelStatus label_blobs(ConstGrayView image, int threshold, Polarity polarity,
                        LabellingWorkspace& ws) noexcept {
  ws.blob_count_ = 0;
  ws.dropped_ = 0;
  if (image.width() > ws.max_width_ || image.height() > ws.max_height_) {
    return LabelStatus::image_too_large;
  }
  if (image.empty()) return LabelStatus::ok;
  auto* runs = ws.runs_.data();
  std::int32_t* parent = ws.parent_.data();
  const bool above = polarity != Polarity::dark;
  std::size_t count = 0;
  std::size_t prev_begin = 0;
  std::size_t prev_end = 0;
  for (int y = 0; y < image.height(); ++y) {
    const std::size_t begin = count;
    row_mask(image.row(y), image.width(), threshold, above, ws.bits_.data());
    count = row_runs(ws.bits_.data(), image.width(), y, runs, count);
    std::size_t j = prev_begin;
    for (std::size_t i = begin; i < count; ++i) {
      parent[i] = static_cast<std::int32_t>(i);
      const int a = runs[i].x0 - 1;
      const int b = runs[i].x1 + 1;
      while (j < prev_end && runs[j].x1 < a) ++j;
      for (std::size_t k = j; k < prev_end && runs[k].x0 <= b; ++k) {
        const std::int32_t ra = find_root(parent, static_cast<std::int32_t>(k));
        const std::int32_t rb = find_root(parent, static_cast<std::int32_t>(i));
        if (ra == rb) continue;
        // The earlier run is the root, so a blob's root is its first run.
        if (ra < rb)
          parent[rb] = ra;
        else
          parent[ra] = rb;
      }
    }
    prev_begin = begin;
    prev_end = count;
  }
  // Roots come before their members: one pass numbers the blobs and accumulates them.
  const int last_x = image.width() - 1;
  const int last_y = image.height() - 1;
  std::int32_t* label = ws.label_.data();
  for (std::size_t i = 0; i < count; ++i) {
    const auto root = static_cast<std::size_t>(find_root(parent, static_cast<std::int32_t>(i)));
    const auto& run = runs[i];
    if (root == i) {
      if (ws.blob_count_ == ws.blobs_.size()) {
        ++ws.dropped_;
        label[i] = -1;
        continue;
      }
      label[i] = static_cast<std::int32_t>(ws.blob_count_);
      ws.blobs_[ws.blob_count_++] = {{run.x0, run.y, run.x1 + 1, run.y + 1}, 0, false};
    } else {
      label[i] = label[root];
      if (label[i] < 0) continue;
    }
    // While accumulating, box.width/height hold the exclusive right/bottom bounds.
    Blob& blob = ws.blobs_[static_cast<std::size_t>(label[i])];
    blob.box.x = std::min(blob.box.x, run.x0);
    blob.box.width = std::max(blob.box.width, run.x1 + 1);
    blob.box.height = std::max(blob.box.height, run.y + 1);
    blob.area_px += run.x1 - run.x0 + 1;
    blob.touches_border =
        blob.touches_border || run.x0 == 0 || run.x1 == last_x || run.y == 0 || run.y == last_y;
  }
  for (std::size_t b = 0; b < ws.blob_count_; ++b) {
    Box& box = ws.blobs_[b].box;
    box.width -= box.x;
    box.height -= box.y;
  }
  return ws.dropped_ == 0 ? LabelStatus::ok : LabelStatus::too_many_blobs;
}

}  // namespace kiloservo::detect
