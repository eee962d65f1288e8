// SPDX-License-Identifier: MIT
// FrameEncoder: image in, stage position out — the tracking detector (detect/tracking_detector.hpp)
// fed by the visual encoder's prediction (visual_encoder.hpp), the loop's first two stages.
//
// Per frame: the encoder predicts the image shift since the last frame, the tracking detector
// measures the features in windows around their predicted edges (or detects the whole frame when
// a check fails or a feature enters), and the encoder turns the centres into the position. A
// faulted encoder makes the next frame a full detection. The lattice vectors the tracker needs
// come from the camera model and the pitch.
//
// Real-time contract: create() validates and allocates; step() is noexcept and allocates nothing.
#pragma once

#include <limits>

#include "kiloservo/calib/telecentric_camera.hpp"
#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/image.hpp"
#include "kiloservo/detect/tracking_detector.hpp"
#include "kiloservo/encoder/visual_encoder.hpp"

namespace kiloservo::encoder {

struct FrameEncoderConfig {
  EncoderConfig encoder;
  detect::TrackingConfig tracking;  // lattice vectors are filled in from the camera and pitch
  bool use_tracking = true;         // false: a full detection every frame
};

class FrameEncoder {
 public:
  static Expected<FrameEncoder> create(const FrameEncoderConfig& config,
                                       const calib::TelecentricCamera& camera, int max_width_px,
                                       int max_height_px);

  // `t_s`: the middle of the frame's exposure.
  EncoderStatus step(ConstGrayView image, double t_s) noexcept;
  // Before servoing, the stage at rest (a camera's warm-up frames): step()'s detection, a full one
  // and then a tracked one with no shift, its results dropped and the encoder untouched. The
  // first frames servoed then find the detection's code and workspace in the caches, not several
  // times slower (a live run's first ten frames took 2 to 6 times their usual detection time).
  void rehearse(ConstGrayView image) noexcept;
  void home(Vec2 position_um = {}) noexcept { encoder_.home(position_um); }
  void home(Vec2 position_um, Vec2 velocity_um_s) noexcept {
    encoder_.home(position_um, velocity_um_s);
  }

  // The commanded acceleration from `from_t_s` on (VisualEncoder::set_acceleration).
  void set_acceleration(Vec2 acceleration_um_s2, double from_t_s,
                        Vec2 for_s = {std::numeric_limits<double>::infinity(),
                                      std::numeric_limits<double>::infinity()}) noexcept {
    encoder_.set_acceleration(acceleration_um_s2, from_t_s, for_s);
  }
  void retime_acceleration(double from_t_s) noexcept { encoder_.retime_acceleration(from_t_s); }

  [[nodiscard]] const VisualEncoder& encoder() const noexcept { return encoder_; }
  [[nodiscard]] const detect::TrackingWorkspace& tracking() const noexcept { return tracking_; }
  [[nodiscard]] detect::TrackStatus track_status() const noexcept { return track_status_; }
  [[nodiscard]] const detect::TrackingConfig& tracking_config() const noexcept {
    return config_.tracking;
  }

 private:
  FrameEncoder(const FrameEncoderConfig& config, VisualEncoder encoder, int max_width_px,
               int max_height_px);
  FrameEncoderConfig config_;
  VisualEncoder encoder_;
  detect::TrackingWorkspace tracking_;
  detect::TrackStatus track_status_ = detect::TrackStatus::full_detection;
};

}  // namespace kiloservo::encoder
