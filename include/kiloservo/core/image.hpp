// SPDX-License-Identifier: MIT
// Images: a non-owning view with a row stride, and an owning 8-bit buffer.
//
// Pixel (x, y) is column x, row y; the centre of the top-left pixel is (0, 0) (DESIGN.md).
// A view never owns memory, so a camera's buffer is used in place: the stride (in elements, not
// bytes) may exceed the width. Views are cheap to copy and allocate nothing; an Image allocates
// once, at construction.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace kiloservo {

template <typename T>
class ImageView {
 public:
  constexpr ImageView() noexcept = default;
  constexpr ImageView(T* data, int width, int height, std::ptrdiff_t stride) noexcept
      : data_(data), width_(width), height_(height), stride_(stride) {}
  constexpr ImageView(T* data, int width, int height) noexcept
      : ImageView(data, width, height, width) {}
  // A view of T is also a view of const T.
  template <typename U>
  requires std::is_same_v<const U, T>
  constexpr ImageView(ImageView<U> other) noexcept  // NOLINT: implicit by design
      : ImageView(other.data(), other.width(), other.height(), other.stride()) {}

  [[nodiscard]] constexpr int width() const noexcept { return width_; }
  [[nodiscard]] constexpr int height() const noexcept { return height_; }
  [[nodiscard]] constexpr std::ptrdiff_t stride() const noexcept { return stride_; }
  [[nodiscard]] constexpr bool empty() const noexcept { return width_ <= 0 || height_ <= 0; }
  [[nodiscard]] constexpr T* data() const noexcept { return data_; }
  [[nodiscard]] constexpr T* row(int y) const noexcept { return data_ + y * stride_; }
  [[nodiscard]] constexpr T& operator()(int x, int y) const noexcept { return row(y)[x]; }

  // The sub-image [x, x + w) × [y, y + h); the caller keeps it inside this view.
  [[nodiscard]] constexpr ImageView sub(int x, int y, int w, int h) const noexcept {
    return {data_ + y * stride_ + x, w, h, stride_};
  }

 private:
  T* data_ = nullptr;
  int width_ = 0;
  int height_ = 0;
  std::ptrdiff_t stride_ = 0;
};

using GrayView = ImageView<std::uint8_t>;
using ConstGrayView = ImageView<const std::uint8_t>;

// An owning, contiguous 8-bit image (stride == width).
class Image {
 public:
  Image() = default;
  Image(int width, int height, std::uint8_t fill = 0)
      : width_(width),
        height_(height),
        pixels_(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), fill) {}

  [[nodiscard]] int width() const noexcept { return width_; }
  [[nodiscard]] int height() const noexcept { return height_; }
  [[nodiscard]] GrayView view() noexcept { return {pixels_.data(), width_, height_}; }
  [[nodiscard]] ConstGrayView view() const noexcept { return {pixels_.data(), width_, height_}; }
  [[nodiscard]] std::span<std::uint8_t> pixels() noexcept { return pixels_; }
  [[nodiscard]] std::span<const std::uint8_t> pixels() const noexcept { return pixels_; }

 private:
  int width_ = 0;
  int height_ = 0;
  std::vector<std::uint8_t> pixels_;
};

}  // namespace kiloservo
