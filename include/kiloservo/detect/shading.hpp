// SPDX-License-Identifier: MIT
// A grey threshold that follows the shading of a frame where Otsu's one global threshold cannot.
//
// Vignetting or uneven light dims a frame towards its edges. Where it dims the features below
// the global threshold they are lost (features 30 grey over the substrate, 30 % vignetting: 14 of
// 77 lost at the corners); where it dims them to near the threshold their blobs shrink and the
// coarse edges, found at the global mid-level, lie pixels off (60 % vignetting: centres 1.3 px
// off, reported as good).
//
// So the frame is cut into tiles of at least 128 px (at most 8 × 8), and each tile's histogram,
// from the global histogram's samples, gets Otsu's split. (In full greys: coarser bins shrink a
// class's spread, and pure noise in bins of 4 grey passes the separation of two classes.)
// A tile whose two classes are as far apart as a frame's must be (DetectorConfig::
// min_contrast_grey, min_separation), each class at least 5 % of its samples, has a level: the
// midpoint of its two class means. The frame is shaded when the global threshold lies outside
// the middle half of some such tile's two means, or when the global split has not two classes
// but some tile has (features 30 grey over the substrate, 30 % vignetting: the shading spreads
// the classes to 3.9 of their pooled deviation, the tiles' 6 to 11); then the threshold is the
// tiles' levels,
// bilinear between the tiles' centres (held beyond the outer ones), a tile without two classes
// (substrate only, features only) taking the mean of its measured neighbours', out to the
// nearest. An evenly lit frame is not shaded and is detected as before with the global threshold.
//
// The threshold is the level, rounded down, at the middle of blocks of 16 columns by 4 rows,
// tabled once per frame: a row's thresholds are a copy of 16-byte runs.
//
// The tiles' histograms are the global histogram's samples, so the frame's histogram is their
// sum: what the field adds to a frame is the tiles' splits (a few µs: detect_benchmark).
//
// Real-time contract: the constructor allocates for the largest frame; sample(), judge() and the
// lookups are noexcept and allocate nothing; sample() takes time linear in the pixels sampled.
#pragma once

#include <cstdint>
#include <vector>

#include "kiloservo/core/image.hpp"
#include "kiloservo/detect/otsu.hpp"

namespace kiloservo::detect {

class ShadingField {
 public:
  static constexpr int kTilePx = 64;      // at least
  static constexpr int kMaxTiles = 16;    // in all
  static constexpr int kBlockPx = 16;     // columns of one threshold
  static constexpr int kBandPx = 4;       // rows of one threshold
  static constexpr double kMinClassShare = 0.05;

  ShadingField() = default;
  ShadingField(int max_width, int max_height);

  // The tiles' histograms of `image`, sampled as compute_histogram() samples it, and their sum,
  // the frame's, into `global` (compute_histogram()'s, at no further cost).
  void sample(ConstGrayView image, int row_step, int column_step, Histogram& global) noexcept;

  // Whether the frame sampled is shaded against the `global` split — always, where some tile
  // has a level and the global split has not two classes (`global_two_classes`: shading that
  // spreads both classes until they overlap); a tile has a level if its split passes
  // `min_contrast_grey` and `min_separation`. Shaded, the field is set.
  bool judge(const OtsuResult& global, bool global_two_classes, double min_contrast_grey,
             double min_separation) noexcept;

  [[nodiscard]] bool shaded() const noexcept { return shaded_; }
  // Tiles with a level of their own, of all.
  [[nodiscard]] int measured_tiles() const noexcept { return measured_; }
  [[nodiscard]] int tiles() const noexcept { return tiles_x_ * tiles_y_; }

  // The level at image point (x, y), bilinear between the tiles' centres.
  [[nodiscard]] double level_at(double x, double y) const noexcept;

  // The thresholds of pixels x0 .. x0 + width - 1 of image row y (foreground g > threshold),
  // inside the frame last measured; only where shaded().
  void row_thresholds(int y, int x0, int width, std::uint8_t* out) const noexcept;

 private:
  struct Classes {
    double low, high;  // the two class means
  };
  [[nodiscard]] const Classes& tile(int i, int j) const noexcept {
    return classes_[static_cast<std::size_t>(j * tiles_x_ + i)];
  }
  // The class means at an image point, bilinear between the tiles' centres.
  [[nodiscard]] Classes classes_at(double x, double y) const noexcept;
  [[nodiscard]] double tile_centre_x(int i) const noexcept {
    return (i + 0.5) * width_ / tiles_x_ - 0.5;
  }
  [[nodiscard]] double tile_centre_y(int j) const noexcept {
    return (j + 0.5) * height_ / tiles_y_ - 0.5;
  }

  int max_width_ = 0;
  int max_height_ = 0;
  int width_ = 0;
  int height_ = 0;
  int tiles_x_ = 1;
  int tiles_y_ = 1;
  int measured_ = 0;
  bool shaded_ = false;
  std::vector<Histogram> counts_;  // per tile, row-major: its histogram, and a second table
  std::vector<HistogramMoments> moments_;  // per tile
  std::vector<Classes> classes_;      // per tile
  std::vector<std::uint8_t> known_;  // per tile: classes set
  std::vector<std::uint8_t> next_known_;
  std::vector<Classes> next_classes_;
  std::vector<std::uint8_t> table_;  // per band of kBandPx rows, per block of kBlockPx columns
  int blocks_ = 0;                   // per band
};

}  // namespace kiloservo::detect
