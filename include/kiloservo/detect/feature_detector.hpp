// SPDX-License-Identifier: MIT
// FeatureDetector: the sub-pixel centres of the complete rectangular features in one frame.
//
// Stages: Otsu threshold (otsu.hpp; edge_fit: one that follows the shading where the frame needs
// it, shading.hpp) → run-based labelling (labelling.hpp) → gates (incomplete,
// noise, dust, merged) → a centre per accepted blob, by one of two methods:
//   paper     section 3.2 of the paper, as written (paper_centre.hpp);
//   edge_fit  sub-pixel edge points along the straight length of all four edges (corners
//             excluded) by the unbiased area estimator (subpixel_edge.hpp), with substrate and
//             feature levels measured locally along each edge (vignetting), a robust line per
//             edge (edge_fit.hpp), and the centre, size, orientation and fit residual from them.
//
// Use: validate(config) once; DetectorWorkspace workspace(config, max_width, max_height); then
// per frame detect(image, config, workspace) and read workspace.features().
//
// Real-time contract: the workspace allocates everything at construction; detect() is noexcept,
// allocates nothing, and takes time linear in the pixels. It works on any strided view (a camera
// buffer in place). A frame without features (uniform, noise only, too little contrast) is not an
// error: the list is empty and the status ok.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/image.hpp"
#include "kiloservo/core/vec2.hpp"
#include "kiloservo/detect/edge_fit.hpp"
#include "kiloservo/detect/edge_window.hpp"
#include "kiloservo/detect/labelling.hpp"
#include "kiloservo/detect/otsu.hpp"
#include "kiloservo/detect/shading.hpp"

namespace kiloservo::io {
class ConfigSchema;
}

namespace kiloservo::detect {

enum class Method { paper, edge_fit };

struct DetectorConfig {
  Method method = Method::edge_fit;
  Polarity polarity = Polarity::automatic;  // automatic: bright, and dark if bright finds none
  // The Otsu histogram samples every n-th pixel of every m-th row: features at least
  // min_size_px tall and wide are always sampled, and the threshold of a two-level image needs
  // far fewer pixels than a frame holds (a 619 x 75 frame: ~5,800 of its 46,000).
  int histogram_row_step = 4;
  int histogram_column_step = 2;
  // A frame has features only if Otsu's two class means are at least min_contrast_grey apart
  // and at least min_separation of their pooled standard deviation (OtsuResult::separation()):
  // Gaussian noise alone gives 2.65 at any σ, a uniform ramp 3.46; the default scene 11.0,
  // features 20 and 10 grey above the substrate at noise σ 2 7.2 and 4.5 (`detect --format
  // json`). A unimodal sample can pass (a narrow peak with a long thin tail): the gates after
  // it still hold. The floor in grey levels is for nearly noise-free frames, where 8-bit steps
  // are all there is. edge_fit: or if a tile of the frame has two classes so apart, in a frame
  // whose shading spreads the global ones until they overlap (shading.hpp).
  double min_contrast_grey = 4;
  double min_separation = 4;
  // Gates on the thresholded blobs (features touching the border are always rejected).
  int min_area_px = 16;
  int min_size_px = 4;  // box width and height
  // Blob area / box area: rejects merged pairs bridged by a defect. A 71 × 26 px rectangle turned
  // by 25° fills 0.46 of its box, a square turned by 35° 0.52 (0.6 refused rectangles beyond 12°).
  double min_fill = 0.45;
  double size_tolerance =
      0.25;                   // box width/height within ±25 % of the frame's median (or expected)
  int expected_width_px = 0;  // 0: the median of the frame's candidates
  int expected_height_px = 0;
  // edge_fit
  // Half width of the area window around an edge: the smallest, widened by whole pixels to
  // about 2σ for a feature whose blur σ needs it, up to the largest (edge_window.hpp).
  double edge_window_px = 2.0;
  double max_edge_window_px = 8.0;
  // A feature whose edge windows may reach the image border is complete only if its fitted width
  // and height are those of the frame's features clear of the border (their median), within
  // this fraction and at least 0.5 px: a feature that the border cuts may keep off it in the
  // thresholded image where it is shaded below the threshold, and its fitted edge there is the
  // threshold's, not its own (features 30 grey over the substrate, 30 % vignetting).
  double border_size_tolerance = 0.02;
  double corner_margin_px = 3.0;  // edge points this close to a corner are not used
  // A fit whose edge points scatter about their lines by more than this (the feature's quality,
  // RMS over the four edges) did not find straight edges: not reported. Clean frames give 0.02
  // px, read noise σ 12 grey 0.16 px, features 20 grey over the substrate 0.22 px; failed fits
  // (a square turned by 40 to 45°, beyond the two edge directions) 2 to 3.5 px.
  double max_quality_px = 1.0;
  int max_features = 1024;
  int max_edge_points = 1 << 16;  // recorded for overlays; beyond it, points are not recorded
};

// Every violation, one line each: "detect: edge_window_px = 0: must be in [1, 8]".
Error validate(const DetectorConfig& config);
// The numeric fields as the config file's [detect] keys, with their ranges (method and polarity
// are the commands' options).
void bind(io::ConfigSchema& schema, DetectorConfig& config);

// Whether a frame of this Otsu split may hold features (min_contrast_grey, min_separation).
bool enough_contrast(const OtsuResult& otsu, const DetectorConfig& config) noexcept;

struct Feature {
  Vec2 centre_px;                // DESIGN.md pixel convention
  Box box;                       // the thresholded blob's pixel-accurate bounding box
  double width_px = 0.0;         // edge_fit: distance between the left and right edge lines
  double height_px = 0.0;        // edge_fit: distance between the top and bottom edge lines
  double orientation_deg = 0.0;  // edge_fit: angle of the feature's x axis, atan2(dy, dx)
  double quality_px = 0.0;       // edge_fit: RMS residual of the edge points (px); paper: 0
  // edge_fit: the blur σ of its edges (px, pixel_locking.hpp), measured on those clear of
  // neighbours and of the image border (where none is clear of neighbours, on all inside the
  // image), a figure of focus that sets its edge window (edge_window.hpp); NaN where none is
  // inside the image (and paper).
  double blur_px = std::numeric_limits<double>::quiet_NaN();
  std::uint32_t first_point = 0;  // its edge points in DetectorWorkspace::edge_points()
  std::uint32_t point_count = 0;
};

enum class DetectStatus {
  ok,
  image_too_small,    // narrower or lower than 3 px
  image_too_large,    // larger than the workspace was sized for
  too_many_blobs,     // the labelling's capacity overflowed (noise): features may be missing
  too_many_features,  // more accepted features than max_features: the first ones are kept
};

const char* to_string(DetectStatus status) noexcept;

class DetectorWorkspace {
 public:
  DetectorWorkspace(const DetectorConfig& config, int max_width, int max_height);

  [[nodiscard]] std::span<const Feature> features() const noexcept {
    return {features_.data(), feature_count_};
  }
  [[nodiscard]] std::span<const Vec2> edge_points() const noexcept {
    return {points_.data(), point_count_};
  }
  // edge_fit: each feature's four edge lines (top, bottom, left, right), in the order of
  // features(); paper: lines that are not valid().
  [[nodiscard]] std::span<const std::array<EdgeLine, 4>> edge_lines() const noexcept {
    return {lines_.data(), feature_count_};
  }
  [[nodiscard]] int threshold() const noexcept { return otsu_.threshold; }
  // The last frame's Otsu split: class means and their separation (enough_contrast()).
  [[nodiscard]] const OtsuResult& otsu() const noexcept { return otsu_; }
  [[nodiscard]] Polarity polarity_used() const noexcept { return polarity_used_; }
  // edge_fit: whether the last frame's threshold followed its shading (shading.hpp), and the field.
  [[nodiscard]] bool shaded() const noexcept { return shaded_; }
  [[nodiscard]] const ShadingField& shading() const noexcept { return shading_; }
  [[nodiscard]] const LabellingWorkspace& labelling() const noexcept { return labelling_; }
  // Counters of the last frame.
  [[nodiscard]] int rejected_incomplete() const noexcept { return rejected_incomplete_; }
  [[nodiscard]] int rejected_size() const noexcept { return rejected_size_; }
  [[nodiscard]] int failed_fits() const noexcept { return failed_fits_; }
  // Pixels at 255, estimated from the histogram's sample.
  [[nodiscard]] int saturated_px() const noexcept { return saturated_px_; }
  // The edge pass's windows and their pixel-locking models (edge_window_px and up).
  [[nodiscard]] const EdgeWindows& edge_windows() const noexcept { return windows_; }

 private:
  friend struct DetectorAccess;
  LabellingWorkspace labelling_;
  EdgeWindows windows_;
  Histogram histogram_{};
  OtsuResult otsu_;
  ShadingField shading_;
  bool shaded_ = false;
  Polarity polarity_used_ = Polarity::bright;
  std::vector<Feature> features_;
  std::vector<std::array<EdgeLine, 4>> lines_;
  std::size_t feature_count_ = 0;
  std::vector<Vec2> points_;
  std::size_t point_count_ = 0;
  std::vector<int> sizes_;      // median scratch
  std::vector<double> fitted_;  // fitted widths and heights of the features clear of the border
  // Per-edge scratch, one entry per point along an edge.
  std::vector<double> s_, t_, sums_, outside_, scratch_;
  std::vector<double> substrate_;
  std::vector<std::uint8_t> inlier_;
  std::vector<std::int32_t> grey_;     // per-profile grey sums and window ends, window runs
  std::vector<float> d_, residual_f_;  // the fast path's positions (per edge) and residuals
  int rejected_incomplete_ = 0;
  int rejected_size_ = 0;
  int failed_fits_ = 0;
  int saturated_px_ = 0;
};

DetectStatus detect(ConstGrayView image, const DetectorConfig& config,
                    DetectorWorkspace& workspace) noexcept;

// detect() in a part of a frame with the grey levels of an earlier detection of a whole frame
// (`levels`: its Otsu threshold, class means, shading and polarity) instead of the part's own
// histogram, so that a feature in the part is thresholded as in the whole frame; the part's
// pixel (0, 0) is the frame's (x0, y0). `workspace` gives the results (in the part's pixels); it
// may be sized for the part only.
DetectStatus detect_part(ConstGrayView part, int x0, int y0, const DetectorConfig& config,
                         const DetectorWorkspace& levels, DetectorWorkspace& workspace) noexcept;

}  // namespace kiloservo::detect
