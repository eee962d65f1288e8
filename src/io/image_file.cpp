// SPDX-License-Identifier: MIT
#include "kiloservo/io/image_file.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>

#include "kiloservo/io/atomic_file.hpp"
#include "kiloservo/io/pgm.hpp"
#include "kiloservo/io/png.hpp"

namespace kiloservo::io {
namespace {

bool ends_with(std::string_view s, std::string_view suffix) {
  if (s.size() < suffix.size()) return false;
  for (std::size_t i = 0; i < suffix.size(); ++i) {
    const char c = s[s.size() - suffix.size() + i];
    const char lower = (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c;
    if (lower != suffix[i]) return false;
  }
  return true;
}

}  // namespace

Expected<std::vector<std::uint8_t>> read_file_bytes(const std::string& path) {
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(path.c_str(), "rb"),
                                                       &std::fclose);
  if (!file) return Error(path + ": cannot open: " + std::strerror(errno));
  std::vector<std::uint8_t> bytes;
  constexpr std::size_t kMaxBytes = std::size_t{1} << 30;
  std::uint8_t chunk[65536];
  for (;;) {
    const std::size_t n = std::fread(chunk, 1, sizeof chunk, file.get());
    bytes.insert(bytes.end(), chunk, chunk + n);
    if (bytes.size() > kMaxBytes)
      return Error(path + ": larger than 1 GiB: not an input kiloservo reads");
    if (n < sizeof chunk) break;
  }
  if (std::ferror(file.get()) != 0) return Error(path + ": read error: " + std::strerror(errno));
  return bytes;
}

Expected<Image> read_image(const std::string& path) {
  auto bytes = read_file_bytes(path);
  if (!bytes) return bytes.error();
  const auto& b = *bytes;
  if (b.size() >= 2 && b[0] == 'P' && b[1] >= '1' && b[1] <= '7')
    return decode_pgm(b, path);  // any Netpbm
  if (b.size() >= 4 && b[0] == 0x89 && b[1] == 'P' && b[2] == 'N' && b[3] == 'G')
    return decode_png(b, path);
  if (b.empty()) return Error(path + ": the file is empty: expected a PGM (P5) or PNG image");
  return Error(path + ": not an image kiloservo reads: expected a binary PGM (P5) or a PNG");
}

Expected<void> write_image(const std::string& path, ConstGrayView image, std::string_view comment) {
  if (image.empty()) return Error(path + ": refusing to write an empty image");
  if (ends_with(path, ".pgm")) {
    const auto bytes = encode_pgm(image, comment);
    return write_file_atomically(path, {reinterpret_cast<const char*>(bytes.data()), bytes.size()});
  }
  if (ends_with(path, ".png")) {
    auto bytes = encode_png(image);
    if (!bytes) return Error(path + ": " + bytes.error().what());
    return write_file_atomically(path,
                                 {reinterpret_cast<const char*>(bytes->data()), bytes->size()});
  }
  return Error(path + ": unknown image type: the name must end in .pgm or .png");
}

}  // namespace kiloservo::io
