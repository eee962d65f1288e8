// SPDX-License-Identifier: MIT
// Run-based connected-component labelling of a thresholded image: each blob's bounding box,
// area and its longest line of pixels along the image border (which of those are incomplete is
// the detector's rule: feature_detector.cpp).
//
// The foreground pixels of each row form runs; a run joins every run of the row above that it
// touches (8-connectivity, as OpenCV's findContours), through a union-find over the runs. This
// gives the same components and boxes as contour following, in one pass over the pixels and
// without a binary image. Blobs come in the order of their first pixel (row-major).
//
// Speed: each row's mask is a bit set (16 or 32 pixels per compare); a row whose mask is the row
// above's (the inside of rectangles: 60 of the default frame's 75 rows) takes the runs above
// with their blobs, without finding its runs or their neighbours again.
//
// Real-time contract: the workspace is sized once for the largest image; label_blobs() is
// noexcept, allocates nothing and takes time linear in the pixels plus the runs.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "kiloservo/core/image.hpp"

namespace kiloservo::detect {

// Which side of the threshold a feature is on.
enum class Polarity {
  bright,     // features brighter than the substrate: foreground is g > threshold
  dark,       // features darker than the substrate: foreground is g <= threshold
  automatic,  // whichever gives more accepted features (the detector tries both)
};

// A pixel-accurate box: columns x .. x + width - 1, rows y .. y + height - 1 (OpenCV's Rect).
struct Box {
  int x = 0;
  int y = 0;
  int width = 0;
  int height = 0;
};

struct Blob {
  Box box;
  int area_px = 0;
  int border_px = 0;  // its longest line of adjacent pixels along one image border
};

enum class LabelStatus {
  ok,
  image_too_large,  // the image exceeds the workspace's size
  too_many_blobs,   // more blobs than the workspace holds: the first ones are kept
};

class RowThresholds;

class LabellingWorkspace {
 public:
  LabellingWorkspace() = default;
  LabellingWorkspace(int max_width, int max_height, int max_blobs);

  [[nodiscard]] int max_width() const noexcept { return max_width_; }
  [[nodiscard]] int max_height() const noexcept { return max_height_; }
  [[nodiscard]] std::span<const Blob> blobs() const noexcept {
    return {blobs_.data(), blob_count_};
  }
  // Blobs not kept in the last call (beyond max_blobs).
  [[nodiscard]] std::size_t dropped_blobs() const noexcept { return dropped_; }

 private:
  struct Run {
    int x0;
    int x1;  // inclusive
    int y;
  };
  template <class RowMaskOf>
  friend LabelStatus label_rows(ConstGrayView image, LabellingWorkspace& workspace,
                                RowMaskOf mask) noexcept;
  friend LabelStatus label_blobs(ConstGrayView image, const RowThresholds& thresholds,
                                 Polarity polarity, LabellingWorkspace& workspace) noexcept;
  int max_width_ = 0;
  int max_height_ = 0;
  std::vector<Run> runs_;
  std::vector<std::int32_t> parent_;      // union-find over the runs
  std::vector<std::int32_t> label_;       // each run's blob index (-1: dropped)
  std::vector<std::uint64_t> bits_;       // two rows' foreground masks (this one and the one above)
  std::vector<std::uint8_t> thresholds_;  // a row's, with RowThresholds
  std::vector<Blob> blobs_;
  // Per blob while labelling: the last row with a pixel in the first and in the last column, and
  // the lengths of those lines so far.
  struct Sides {
    int left_row, left_px, right_row, right_px;
  };
  std::vector<Sides> sides_;
  std::size_t blob_count_ = 0;
  std::size_t dropped_ = 0;
};

// Labels the pixels on `polarity`'s side of `threshold` (bright or dark; automatic = bright).
LabelStatus label_blobs(ConstGrayView image, int threshold, Polarity polarity,
                        LabellingWorkspace& workspace) noexcept;

// label_blobs() with a threshold per pixel, given row by row: fill(y, out) writes row y's, one per
// pixel of the image's width (a threshold that follows the shading: shading.hpp).
class RowThresholds {
 public:
  virtual void fill(int y, std::uint8_t* out) const noexcept = 0;

 protected:
  ~RowThresholds() = default;
};

LabelStatus label_blobs(ConstGrayView image, const RowThresholds& thresholds, Polarity polarity,
                        LabellingWorkspace& workspace) noexcept;

}  // namespace kiloservo::detect
