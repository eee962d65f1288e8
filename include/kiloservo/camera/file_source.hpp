// SPDX-License-Identifier: MIT
// FileSource: image files (PGM/PNG, sorted by name) played as a camera at a frame rate — for
// running the loop on recorded frames. All images are read and checked at create() (same size);
// next() paces them at the frame period and reports kClosed after the last one. The exposure
// time of frame k is start + k·T.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "kiloservo/camera/frame_source.hpp"

namespace kiloservo::camera {

class FileSource final : public FrameSource {
 public:
  // `pattern`: a glob (`*`, `?`, `[...]` in the file name part) or a single file.
  static Expected<std::unique_ptr<FileSource>> create(const std::string& pattern, double fps);

  Expected<void> start() override;
  FrameStatus next(Frame& frame, double timeout_s) noexcept override;
  void release() noexcept override {}
  void stop() noexcept override { index_ = images_.size(); }
  [[nodiscard]] SourceCounters counters() const noexcept override { return counters_; }
  [[nodiscard]] double frame_period_s() const noexcept override { return period_s_; }
  [[nodiscard]] bool live() const noexcept override { return false; }
  [[nodiscard]] std::size_t size() const noexcept { return images_.size(); }

 private:
  FileSource() = default;
  std::vector<Image> images_;
  std::size_t index_ = 0;
  double period_s_ = 1e-3, start_s_ = 0.0;
  SourceCounters counters_;
};

}  // namespace kiloservo::camera
