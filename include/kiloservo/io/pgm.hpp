// SPDX-License-Identifier: MIT
// Binary PGM (P5), 8-bit: decode from bytes and encode to bytes.
//
// Header tokens may be separated by any white space and '#' comments; maxval must be 255; exactly
// width·height bytes of pixels follow the single white-space byte after maxval (extra bytes are
// an error too, since they mean the header lied). `name` is the input's name in error messages.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/image.hpp"

namespace kiloservo::io {

Expected<Image> decode_pgm(std::span<const std::uint8_t> bytes, std::string_view name);

// `comment` (may hold several lines) is written as '#' lines in the header.
std::vector<std::uint8_t> encode_pgm(ConstGrayView image, std::string_view comment = {});

}  // namespace kiloservo::io
