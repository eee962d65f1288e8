// SPDX-License-Identifier: MIT
#include "kiloservo/camera/file_source.hpp"

#include <glob.h>

#include <algorithm>
#include <chrono>
#include <thread>

#include "kiloservo/io/image_file.hpp"

namespace kiloservo::camera {

Expected<std::unique_ptr<FileSource>> FileSource::create(const std::string& pattern, double fps) {
  Error errors;
  if (!(fps > 0.0) || fps > 100000.0) {
    errors.add("files: frame rate " + std::to_string(fps) + " fps: must be in (0, 100000]");
  }
  glob_t g{};
  std::vector<std::string> paths;
  if (::glob(pattern.c_str(), 0, nullptr, &g) == 0) {
    for (std::size_t i = 0; i < g.gl_pathc; ++i) paths.emplace_back(g.gl_pathv[i]);
  }
  ::globfree(&g);
  std::sort(paths.begin(), paths.end());
  if (paths.empty()) errors.add("files:" + pattern + ": no file matches");
  if (!errors.empty()) return errors;
  std::unique_ptr<FileSource> s(new FileSource());
  s->period_s_ = 1.0 / fps;
  for (const auto& p : paths) {
    auto image = io::read_image(p);
    if (!image) {
      errors.merge(image.error());
      continue;
    }
    if (!s->images_.empty() && (image->width() != s->images_.front().width() ||
                                image->height() != s->images_.front().height())) {
      errors.add(p + ": size " + std::to_string(image->width()) + "×" +
                 std::to_string(image->height()) + ": must be that of the first image (" +
                 std::to_string(s->images_.front().width()) + "×" +
                 std::to_string(s->images_.front().height()) + ")");
      continue;
    }
    s->images_.push_back(std::move(*image));
  }
  if (!errors.empty()) return errors;
  return s;
}

Expected<void> FileSource::start() {
  index_ = 0;
  start_s_ = host_now_s();
  return {};
}

FrameStatus FileSource::next(Frame& frame, double timeout_s) noexcept {
  if (index_ >= images_.size()) {
    frame.status = FrameStatus::kClosed;
    return frame.status;
  }
  const double due = start_s_ + static_cast<double>(index_ + 1) * period_s_;
  const double now = host_now_s();
  if (due - now > timeout_s) {
    std::this_thread::sleep_for(std::chrono::duration<double>(timeout_s));
    ++counters_.timeouts;
    frame.status = FrameStatus::kTimeout;
    return frame.status;
  }
  if (due > now) std::this_thread::sleep_for(std::chrono::duration<double>(due - now));
  frame.image = images_[index_].view();
  frame.frame_id = index_;
  frame.exposure_s = start_s_ + static_cast<double>(index_) * period_s_;
  frame.arrival_s = host_now_s();
  frame.missed_before = 0;
  frame.status = FrameStatus::kOk;
  ++index_;
  ++counters_.frames;
  return frame.status;
}

}  // namespace kiloservo::camera
