// SPDX-License-Identifier: MIT
// A grey threshold that follows the shading of a frame where Otsu's one global threshold cannot.
//
// Vignetting or uneven light dims a frame towards its edges. Dimmed enough, the global classes
// overlap and the frame was refused whole (features 30 grey over the substrate, 30 % vignetting:
// the classes 3.9 of their pooled deviation apart, the tiles' 6 to 11), or the features dimmed
// near the threshold shrank in the thresholded image and their coarse edges, found at the global
// mid-level, lay pixels off (60 % vignetting: centres 1.3 px off, reported as good; some lost).
//
// So the frame is cut into square tiles of at least 64 px, at most 16 of them (the default strip:
// 9 × 1; 640 × 480: 4 × 3), and each tile's histogram, of the global histogram's samples, gets
// Otsu's split. (In full greys: coarser bins shrink a class's spread, and pure noise in bins of 4
// grey passes for two classes.) A tile whose two classes are as far apart as a frame's must be
// (DetectorConfig::min_contrast_grey, min_separation), each at least 5 % of its samples, has their
// means; a tile without (substrate only, features only, or a tile so shaded that its classes
// overlap) takes the mean of its measured neighbours', out to the nearest. Between the tiles'
// centres the means are bilinear, beyond the outer ones extrapolated linearly to the border.
//
// The frame is shaded when the global threshold leaves the middle half of the two means at a
// tile's centre or, extrapolated, along the border or at a corner — or when the global split has
// not two classes but some tile has. Then the threshold is the midpoint of the two means, the
// level; else the frame is detected as before with the global threshold. (The extrapolation is
// linear, the fall-off of vignetting quadratic: at a 640 × 480 frame's corners with 60 %
// vignetting the level is 20 grey above the middle of the two, still between them.)
//
// The threshold is the level, rounded down, at the middle of blocks of 16 columns by 4 rows,
// tabled once per shaded frame: a row's thresholds are a copy of 16-byte runs.
//
// The tiles' histograms are the global histogram's samples and the frame's histogram their sum:
// what the tiles add to every frame is their splits (detect_benchmark: 4 µs of the default
// frame's 40, 6 % of a 640 × 480 frame's, 3 % of a 2048 × 2048 frame's).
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
  static constexpr int kTilePx = 64;    // at least, square
  static constexpr int kMaxTiles = 16;  // in all
  static constexpr int kBlockPx = 16;   // columns of one threshold
  static constexpr int kBandPx = 4;     // rows of one threshold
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
  std::vector<Histogram> counts_;          // per tile, row-major: its histogram, and a second table
  std::vector<HistogramMoments> moments_;  // per tile
  std::vector<Classes> classes_;           // per tile
  std::vector<std::uint8_t> known_;        // per tile: classes set
  std::vector<std::uint8_t> next_known_;
  std::vector<Classes> next_classes_;
  std::vector<std::uint8_t> table_;  // per band of kBandPx rows, per block of kBlockPx columns
  int blocks_ = 0;                   // per band
};

}  // namespace kiloservo::detect
