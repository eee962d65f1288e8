// SPDX-License-Identifier: MIT
#include "kiloservo/io/pgm.hpp"

#include <cstring>

#include "kiloservo/io/image_limits.hpp"

namespace kiloservo::io {
namespace {

bool is_space(std::uint8_t c) {
  return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
}

// Reads the next decimal header token after white space and comments; false when there is none.
bool next_number(std::span<const std::uint8_t> bytes, std::size_t& pos, std::int64_t& value) {
  for (;;) {
    while (pos < bytes.size() && is_space(bytes[pos])) ++pos;
    if (pos < bytes.size() && bytes[pos] == '#') {
      while (pos < bytes.size() && bytes[pos] != '\n' && bytes[pos] != '\r') ++pos;
      continue;
    }
    break;
  }
  if (pos >= bytes.size() || bytes[pos] < '0' || bytes[pos] > '9') return false;
  value = 0;
  while (pos < bytes.size() && bytes[pos] >= '0' && bytes[pos] <= '9') {
    value = value * 10 + (bytes[pos] - '0');
    if (value > (std::int64_t{1} << 40)) return false;
    ++pos;
  }
  return true;
}

}  // namespace

Expected<Image> decode_pgm(std::span<const std::uint8_t> bytes, std::string_view name) {
  const std::string file(name);
  if (bytes.size() < 2 || bytes[0] != 'P' || bytes[1] != '5') {
    if (bytes.size() >= 2 && bytes[0] == 'P' && bytes[1] >= '1' && bytes[1] <= '7') {
      return Error(file + ": Netpbm type 'P" + static_cast<char>(bytes[1]) +
                   "': only binary 8-bit greyscale PGM ('P5') is supported");
    }
    return Error(file + ": not a binary PGM file: it must start with 'P5'");
  }
  std::size_t pos = 2;
  std::int64_t width = 0;
  std::int64_t height = 0;
  std::int64_t maxval = 0;
  if (!next_number(bytes, pos, width) || !next_number(bytes, pos, height) ||
      !next_number(bytes, pos, maxval)) {
    return Error(file + ": PGM header is incomplete: it needs width, height and maxval");
  }
  if (pos >= bytes.size() || !is_space(bytes[pos])) {
    return Error(file + ": PGM header must end with one white-space byte after maxval");
  }
  ++pos;
  if (maxval != 255) {
    return Error(file + ": PGM maxval is " + std::to_string(maxval) +
                 ": only 8-bit (255) is supported");
  }
  if (width <= 0 || height <= 0) {
    return Error(file + ": PGM size " + std::to_string(width) + " x " + std::to_string(height) +
                 ": width and height must be at least 1");
  }
  if (width > kMaxImageSidePx || height > kMaxImageSidePx || width * height > kMaxImagePixels) {
    return Error(file + ": PGM size " + std::to_string(width) + " x " + std::to_string(height) +
                 ": exceeds the limit of " + std::to_string(kMaxImageSidePx) + " px a side and " +
                 std::to_string(kMaxImagePixels) + " px in all");
  }
  const auto expected = static_cast<std::size_t>(width * height);
  const std::size_t available = bytes.size() - pos;
  if (available < expected) {
    return Error(file + ": PGM data is truncated: " + std::to_string(available) + " of " +
                 std::to_string(expected) + " pixel bytes present");
  }
  if (available > expected) {
    return Error(file + ": PGM has " + std::to_string(available - expected) +
                 " bytes after the pixel data: the header's size does not match the file");
  }
  Image image(static_cast<int>(width), static_cast<int>(height));
  std::memcpy(image.pixels().data(), bytes.data() + pos, expected);
  return image;
}

std::vector<std::uint8_t> encode_pgm(ConstGrayView image, std::string_view comment) {
  std::string header = "P5\n";
  std::size_t start = 0;
  while (start < comment.size()) {
    std::size_t end = comment.find('\n', start);
    if (end == std::string_view::npos) end = comment.size();
    header += "# ";
    header += comment.substr(start, end - start);
    header += '\n';
    start = end + 1;
  }
  header += std::to_string(image.width()) + " " + std::to_string(image.height()) + "\n255\n";
  std::vector<std::uint8_t> out(header.begin(), header.end());
  out.reserve(out.size() +
              static_cast<std::size_t>(image.width()) * static_cast<std::size_t>(image.height()));
  for (int y = 0; y < image.height(); ++y) {
    const std::uint8_t* row = image.row(y);
    out.insert(out.end(), row, row + image.width());
  }
  return out;
}

}  // namespace kiloservo::io
