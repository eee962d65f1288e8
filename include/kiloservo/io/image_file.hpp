// SPDX-License-Identifier: MIT
// Image files: read by content (PGM or PNG, whatever the name), write by the name's ending.
#pragma once

#include <string>
#include <string_view>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/image.hpp"

namespace kiloservo::io {

Expected<Image> read_image(const std::string& path);
// `.pgm` or `.png`; the file appears whole or not at all. `comment` goes into a PGM's header.
Expected<void> write_image(const std::string& path, ConstGrayView image,
                           std::string_view comment = {});

// Reads a whole file; a missing, unreadable or over-large (> 1 GiB) file is an error.
Expected<std::vector<std::uint8_t>> read_file_bytes(const std::string& path);

}  // namespace kiloservo::io
