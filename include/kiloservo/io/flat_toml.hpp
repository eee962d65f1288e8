// SPDX-License-Identifier: MIT
// check_flat_toml(): the shape every kiloservo TOML file has, checked before toml++ parses it.
//
// Each line is blank, a comment, a `[table]` header or `key = value`, with bare (or dotted) keys,
// values that are a number, true, false or a one-line string without escapes, and ASCII outside
// comments (a comment may hold any UTF-8 text, such as "µm"). That is all kiloservo's config and
// calibration files need, and it keeps toml++ 3.x away from inputs its parser mishandles (found by
// fuzzing: some non-ASCII whitespace reaches an unreachable branch; odd table headers such as
// "[*[" or a NUL trip its internal assertions; deep arrays recurse without bound). Every bad line
// is reported (up to 20), as "SOURCE:LINE: what is wrong".
#pragma once

#include <string_view>

#include "kiloservo/core/expected.hpp"

namespace kiloservo::io {

Error check_flat_toml(std::string_view text, std::string_view source);

}  // namespace kiloservo::io
