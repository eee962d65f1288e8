// SPDX-License-Identifier: MIT
// PNG through libpng's simplified API: 8-bit greyscale in and out.
//
// Greyscale PNGs of 1, 2, 4 or 8 bits are read as 8 bits; 16-bit, colour, palette and
// alpha images are rejected with a message that says so (kiloservo never converts silently).
#pragma once

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/image.hpp"

namespace kiloservo::io {

Expected<Image> decode_png(std::span<const std::uint8_t> bytes, std::string_view name);
Expected<std::vector<std::uint8_t>> encode_png(ConstGrayView image);

}  // namespace kiloservo::io
