// SPDX-License-Identifier: MIT
// libFuzzer target: the PNG decoder (libpng's simplified API behind kiloservo's checks).
#include <cstddef>
#include <cstdint>

#include "kiloservo/io/png.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  auto image = kiloservo::io::decode_png({data, size}, "fuzz.png");
  if (image) {
    auto bytes = kiloservo::io::encode_png(image->view());
    if (!bytes) __builtin_trap();
    auto again = kiloservo::io::decode_png(*bytes, "again.png");
    if (!again || again->pixels().size() != image->pixels().size()) __builtin_trap();
  }
  return 0;
}
