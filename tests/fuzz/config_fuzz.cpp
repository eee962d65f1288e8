// SPDX-License-Identifier: MIT
// libFuzzer target: the config file (TOML through toml++, then the schema and the scene's
// cross-field rules). Any input must give a config or an error; a valid config must write a file
// that reads back to itself.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "kiloservo/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto config = kiloservo::parse_config(text, "fuzz.toml");
  if (config) {
    const std::string dump = kiloservo::to_toml(*config);
    auto again = kiloservo::parse_config(dump, "dump.toml");
    if (!again || kiloservo::to_toml(*again) != dump) __builtin_trap();
  }
  return 0;
}
