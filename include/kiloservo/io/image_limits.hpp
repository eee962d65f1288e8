// SPDX-License-Identifier: MIT
// The sizes an image file may have: anything beyond is rejected before memory is allocated.
#pragma once

#include <cstdint>

namespace kiloservo::io {

inline constexpr int kMaxImageSidePx = 16384;
inline constexpr std::int64_t kMaxImagePixels = std::int64_t{64} * 1024 * 1024;

}  // namespace kiloservo::io
