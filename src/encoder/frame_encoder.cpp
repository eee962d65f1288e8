// SPDX-License-Identifier: MIT
#include "kiloservo/encoder/frame_encoder.hpp"

namespace kiloservo::encoder {

Expected<FrameEncoder> FrameEncoder::create(const FrameEncoderConfig& config,
                                            const calib::TelecentricCamera& camera,
                                            int max_width_px, int max_height_px) {
  FrameEncoderConfig c = config;
  const calib::Mat2& a = camera.product_to_image();
  c.tracking.lattice_x_px = a * Vec2{config.encoder.pitch_x_um, 0.0};
  c.tracking.lattice_y_px = a * Vec2{0.0, config.encoder.pitch_y_um};
  Error errors = validate(c.tracking);
  if (max_width_px < 3 || max_height_px < 3) {
    errors.add("frame encoder: image size " + std::to_string(max_width_px) + " x " +
               std::to_string(max_height_px) + ": must be at least 3 x 3 px");
  }
  auto encoder = VisualEncoder::create(c.encoder, camera);
  if (!encoder) errors.merge(encoder.error());
  if (!errors.empty()) return errors;
  return FrameEncoder(c, std::move(*encoder), max_width_px, max_height_px);
}

FrameEncoder::FrameEncoder(const FrameEncoderConfig& config, VisualEncoder encoder,
                           int max_width_px, int max_height_px)
    : config_(config),
      encoder_(std::move(encoder)),
      tracking_(config.tracking, max_width_px, max_height_px) {}

EncoderStatus FrameEncoder::step(ConstGrayView image, double t_s) noexcept {
  if (!config_.use_tracking || encoder_.faulted() || !encoder_.referenced()) tracking_.reset();
  track_status_ =
      detect::track(image, encoder_.predicted_image_shift_px(t_s), config_.tracking, tracking_);
  return encoder_.step(tracking_.features(), t_s);
}

void FrameEncoder::rehearse(ConstGrayView image) noexcept {
  tracking_.reset();
  for (int pass = 0; pass < 2; ++pass) detect::track(image, {}, config_.tracking, tracking_);
  tracking_.reset();
}

}  // namespace kiloservo::encoder
