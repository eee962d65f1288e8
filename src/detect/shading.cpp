// SPDX-License-Identifier: MIT
#include "kiloservo/detect/shading.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace kiloservo::detect {
namespace {

// Where v (px) falls between the centres of n tiles over `size` px: the tile below and the
// weight of the next, extrapolated linearly beyond the outer centres (to the border, half a
// tile); one tile: its own.
void between_centres(double v, int n, int size, int& i0, double& f) noexcept {
  const double u = (v + 0.5) * n / size - 0.5;
  if (n == 1) {
    i0 = 0;
    f = 0.0;
    return;
  }
  i0 = std::clamp(static_cast<int>(std::floor(u)), 0, n - 2);
  f = std::clamp(u - i0, -0.5, 1.5);
}

}  // namespace

ShadingField::ShadingField(int max_width, int max_height)
    : max_width_(std::max(max_width, 0)), max_height_(std::max(max_height, 0)) {
  const std::size_t tiles = kMaxTiles;
  counts_.resize(2 * tiles);
  moments_.resize(tiles);
  classes_.resize(tiles);
  known_.resize(tiles);
  next_known_.resize(tiles);
  next_classes_.resize(tiles);
  const std::size_t bands = static_cast<std::size_t>(max_height_ / kBandPx + 1);
  const std::size_t blocks = static_cast<std::size_t>(max_width_ / kBlockPx + 1);
  table_.resize(bands * blocks);
}

void ShadingField::sample(ConstGrayView image, int row_step, int column_step,
                          Histogram& global) noexcept {
  width_ = image.width();
  height_ = image.height();
  // Square tiles of at least kTilePx, at most kMaxTiles of them.
  const double side = std::max(static_cast<double>(kTilePx),
                               std::sqrt(static_cast<double>(width_) * height_ / kMaxTiles));
  tiles_x_ = std::clamp(static_cast<int>(width_ / side), 1, kMaxTiles);
  tiles_y_ = std::clamp(static_cast<int>(height_ / side), 1, kMaxTiles / tiles_x_);
  if (width_ > max_width_ || height_ > max_height_) {  // no tiles: the frame's histogram only
    tiles_x_ = tiles_y_ = 0;
    compute_histogram(image, row_step, column_step, global);
    return;
  }
  global.fill(0);
  const auto tiles = static_cast<std::size_t>(tiles_x_ * tiles_y_);
  for (std::size_t t = 0; t < 2 * tiles; ++t) counts_[t].fill(0);
  // compute_histogram()'s samples, each into its tile's two tables in turn (two tables break
  // the store-to-load dependency of runs of equal pixels).
  row_step = std::max(row_step, 1);
  const int step = std::max(column_step, 1);
  for (int y = 0, k = 0; y < height_; y += row_step, ++k) {
    const std::uint8_t* row = image.row(y);
    Histogram* tile_row = &counts_[2 * static_cast<std::size_t>(y * tiles_y_ / height_ * tiles_x_)];
    int x = k % step;
    for (int i = 0; i < tiles_x_; ++i) {
      const int end = (i + 1) * width_ / tiles_x_;
      std::uint32_t* a = tile_row[2 * i].data();
      std::uint32_t* b = tile_row[2 * i + 1].data();
      for (; x + step < end; x += 2 * step) {
        ++a[row[x]];
        ++b[row[x + step]];
      }
      if (x < end) {
        ++a[row[x]];
        x += step;
      }
    }
  }
  // At most this many samples in a tile (its columns and rows, each sampled every step).
  const std::int64_t tile_samples = (static_cast<std::int64_t>(width_ / tiles_x_ + 1) / step + 1) *
                                    ((height_ / tiles_y_ + 1) / row_step + 1);
  for (std::size_t t = 0; t < tiles; ++t) {
    Histogram& h = counts_[2 * t];
    const Histogram& other = counts_[2 * t + 1];
    // The occupied range only (a tile's samples span the substrate to the features).
    std::size_t lo = 0, hi = 256;
    while (lo < hi && (h[lo] | other[lo]) == 0) ++lo;
    while (hi > lo && (h[hi - 1] | other[hi - 1]) == 0) --hi;
    const auto add = [&]<class Sum>(Sum) {
      Sum count = 0, sum = 0, squares = 0;
      for (std::size_t g = lo; g < hi; ++g) {
        const std::uint32_t n = h[g] + other[g];
        const auto v = static_cast<Sum>(g);
        h[g] = n;
        global[g] += n;
        count += n;
        sum += v * n;
        squares += v * v * n;
      }
      moments_[t] = {count, sum, squares, lo < hi ? static_cast<int>(lo) : -1,
                     lo < hi ? static_cast<int>(hi) - 1 : -1};
    };
    // In 32 bits where a tile's sums fit (fewer than 65,536 samples: g²·n < 2^32).
    if (tile_samples < 65536) {
      add(std::uint32_t{});
    } else {
      add(std::uint64_t{});
    }
  }
}

bool ShadingField::judge(const OtsuResult& global, bool global_two_classes,
                         double min_contrast_grey, double min_separation) noexcept {
  shaded_ = false;
  measured_ = 0;
  if (tiles_x_ * tiles_y_ <= 1) return false;
  const auto tiles = static_cast<std::size_t>(tiles_x_ * tiles_y_);
  for (std::size_t t = 0; t < tiles; ++t) {
    const OtsuResult r = otsu_threshold(counts_[2 * t], moments_[t]);
    const double total = static_cast<double>(r.count_below + r.count_above);
    const bool two =
        r.contrast() >= min_contrast_grey && r.separation() >= min_separation &&
        static_cast<double>(std::min(r.count_below, r.count_above)) >= kMinClassShare * total;
    known_[t] = two ? 1 : 0;
    classes_[t] = {r.mean_below, r.mean_above};
    measured_ += two ? 1 : 0;
  }
  if (measured_ == 0) return false;
  // The tiles without two classes take their measured neighbours' mean, outwards ring by ring.
  for (int ring = 0; ring < tiles_x_ + tiles_y_; ++ring) {
    bool missing = false;
    for (int j = 0; j < tiles_y_; ++j) {
      for (int i = 0; i < tiles_x_; ++i) {
        const auto t = static_cast<std::size_t>(j * tiles_x_ + i);
        next_known_[t] = known_[t];
        next_classes_[t] = classes_[t];
        if (known_[t] != 0) continue;
        Classes sum{0.0, 0.0};
        int n = 0;
        const int near[4][2] = {{i - 1, j}, {i + 1, j}, {i, j - 1}, {i, j + 1}};
        for (const auto& q : near) {
          if (q[0] < 0 || q[0] >= tiles_x_ || q[1] < 0 || q[1] >= tiles_y_) continue;
          const auto u = static_cast<std::size_t>(q[1] * tiles_x_ + q[0]);
          if (known_[u] == 0) continue;
          sum.low += classes_[u].low;
          sum.high += classes_[u].high;
          ++n;
        }
        if (n == 0) {
          missing = true;
          continue;
        }
        next_known_[t] = 1;
        next_classes_[t] = {sum.low / n, sum.high / n};
      }
    }
    std::copy_n(next_known_.begin(), tiles, known_.begin());
    std::copy_n(next_classes_.begin(), tiles, classes_.begin());
    if (!missing) break;
  }
  // The global threshold must lie in the middle half of the two classes at every tile's centre
  // and, extrapolated from the tiles, along the frame's border and at its corners.
  const double cut = global.threshold + 0.5;  // foreground g > threshold
  const auto outside = [&](double x, double y) {
    const Classes c = classes_at(x, y);
    const double quarter = 0.25 * (c.high - c.low);
    return cut < c.low + quarter || cut > c.high - quarter;
  };
  shaded_ = !global_two_classes;
  const double right = width_ - 1.0, bottom = height_ - 1.0;
  for (int j = 0; j < tiles_y_ && !shaded_; ++j) {
    const double y = tile_centre_y(j);
    shaded_ = outside(0.0, y) || outside(right, y);
    for (int i = 0; i < tiles_x_ && !shaded_; ++i) {
      const double x = tile_centre_x(i);
      shaded_ =
          outside(x, y) || (j == 0 && outside(x, 0.0)) || (j == tiles_y_ - 1 && outside(x, bottom));
    }
  }
  shaded_ = shaded_ || outside(0.0, 0.0) || outside(right, 0.0) || outside(0.0, bottom) ||
            outside(right, bottom);
  if (!shaded_) return false;
  // The thresholds per block and band.
  blocks_ = (width_ + kBlockPx - 1) / kBlockPx;
  const int bands = (height_ + kBandPx - 1) / kBandPx;
  for (int b = 0; b < bands; ++b) {
    const double y = std::min(b * kBandPx + 0.5 * (kBandPx - 1), height_ - 1.0);
    for (int c = 0; c < blocks_; ++c) {
      const double x = std::min(c * kBlockPx + 0.5 * (kBlockPx - 1), width_ - 1.0);
      const double level = std::clamp(std::floor(level_at(x, y)), 0.0, 255.0);
      table_[static_cast<std::size_t>(b * blocks_ + c)] = static_cast<std::uint8_t>(level);
    }
  }
  return true;
}

ShadingField::Classes ShadingField::classes_at(double x, double y) const noexcept {
  int i0 = 0, j0 = 0;
  double fx = 0.0, fy = 0.0;
  between_centres(x, tiles_x_, width_, i0, fx);
  between_centres(y, tiles_y_, height_, j0, fy);
  const int i1 = std::min(i0 + 1, tiles_x_ - 1);
  const int j1 = std::min(j0 + 1, tiles_y_ - 1);
  const auto at = [&](double Classes::*level) {
    const double top = (1.0 - fx) * tile(i0, j0).*level + fx * tile(i1, j0).*level;
    const double low = (1.0 - fx) * tile(i0, j1).*level + fx * tile(i1, j1).*level;
    return std::clamp((1.0 - fy) * top + fy * low, 0.0, 255.0);
  };
  return {at(&Classes::low), at(&Classes::high)};
}

double ShadingField::level_at(double x, double y) const noexcept {
  const Classes c = classes_at(x, y);
  return 0.5 * (c.low + c.high);
}

void ShadingField::row_thresholds(int y, int x0, int width, std::uint8_t* out) const noexcept {
  const std::uint8_t* band =
      table_.data() + static_cast<std::size_t>(std::clamp(y, 0, height_ - 1) / kBandPx) *
                          static_cast<std::size_t>(blocks_);
  int x = 0;
  while (x < width) {
    const int column = std::clamp(x0 + x, 0, width_ - 1);
    const int block = column / kBlockPx;
    const int run = std::min(width - x, (block + 1) * kBlockPx - (x0 + x));
    std::memset(out + x, band[block], static_cast<std::size_t>(std::max(run, 1)));
    x += std::max(run, 1);
  }
}

}  // namespace kiloservo::detect
