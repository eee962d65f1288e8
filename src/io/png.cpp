// SPDX-License-Identifier: MIT
#include "kiloservo/io/png.hpp"

#include <png.h>

#include <cstring>
#include <string>

#include "kiloservo/io/image_limits.hpp"

namespace kiloservo::io {
namespace {

struct PngImage {
  png_image image{};
  PngImage() { image.version = PNG_IMAGE_VERSION; }
  ~PngImage() { png_image_free(&image); }
  PngImage(const PngImage&) = delete;
  PngImage& operator=(const PngImage&) = delete;
};

}  // namespace

Expected<Image> decode_png(std::span<const std::uint8_t> bytes, std::string_view name) {
  const std::string file(name);
  static constexpr std::uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kSignature, 8) != 0) {
    return Error(file + ": not a PNG file: the PNG signature is missing");
  }
  PngImage png;
  if (png_image_begin_read_from_memory(&png.image, bytes.data(), bytes.size()) == 0) {
    return Error(file + ": unreadable PNG: " + png.image.message);
  }
  const png_uint_32 format = png.image.format;
  if ((format & PNG_FORMAT_FLAG_LINEAR) != 0) {
    return Error(file + ": PNG is 16-bit: only 8-bit greyscale is supported");
  }
  if ((format & (PNG_FORMAT_FLAG_COLOR | PNG_FORMAT_FLAG_ALPHA)) != 0) {
    return Error(file + ": PNG has colour or alpha channels: only 8-bit greyscale is supported");
  }
  const auto width = static_cast<std::int64_t>(png.image.width);
  const auto height = static_cast<std::int64_t>(png.image.height);
  if (width <= 0 || height <= 0) {
    return Error(file + ": PNG size " + std::to_string(width) + " x " + std::to_string(height) +
                 ": width and height must be at least 1");
  }
  if (width > kMaxImageSidePx || height > kMaxImageSidePx || width * height > kMaxImagePixels) {
    return Error(file + ": PNG size " + std::to_string(width) + " x " + std::to_string(height) +
                 ": exceeds the limit of " + std::to_string(kMaxImageSidePx) + " px a side and " +
                 std::to_string(kMaxImagePixels) + " px in all");
  }
  png.image.format = PNG_FORMAT_GRAY;
  Image image(static_cast<int>(width), static_cast<int>(height));
  if (png_image_finish_read(&png.image, nullptr, image.pixels().data(),
                            static_cast<png_int_32>(width), nullptr) == 0) {
    return Error(file + ": unreadable PNG data: " + png.image.message);
  }
  return image;
}

Expected<std::vector<std::uint8_t>> encode_png(ConstGrayView image) {
  PngImage png;
  png.image.width = static_cast<png_uint_32>(image.width());
  png.image.height = static_cast<png_uint_32>(image.height());
  png.image.format = PNG_FORMAT_GRAY;
  const auto stride = static_cast<png_int_32>(image.stride());
  png_alloc_size_t size = 0;
  if (png_image_write_get_memory_size(png.image, size, 0, image.data(), stride, nullptr) == 0) {
    return Error(std::string("PNG encoding failed: ") + png.image.message);
  }
  std::vector<std::uint8_t> out(size);
  if (png_image_write_to_memory(&png.image, out.data(), &size, 0, image.data(), stride, nullptr) ==
      0) {
    return Error(std::string("PNG encoding failed: ") + png.image.message);
  }
  out.resize(size);
  return out;
}

}  // namespace kiloservo::io
