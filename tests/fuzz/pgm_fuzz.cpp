// SPDX-License-Identifier: MIT
// libFuzzer target: the PGM decoder. Any input must give an image or an error, never a crash,
// a sanitizer report or an allocation beyond the size limit.
#include <cstddef>
#include <cstdint>

#include "kiloservo/io/image_limits.hpp"
#include "kiloservo/io/pgm.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  auto image = kiloservo::io::decode_pgm({data, size}, "fuzz.pgm");
  if (image) {
    if (image->width() < 1 || image->width() > kiloservo::io::kMaxImageSidePx) __builtin_trap();
    const auto round_trip = kiloservo::io::encode_pgm(image->view());
    auto again = kiloservo::io::decode_pgm(round_trip, "again.pgm");
    if (!again || again->pixels().size() != image->pixels().size()) __builtin_trap();
  }
  return 0;
}
