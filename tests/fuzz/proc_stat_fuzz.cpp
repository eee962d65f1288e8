// SPDX-License-Identifier: MIT
// libFuzzer target: /proc/stat's "cpu" line (runtime/host_steal.hpp). Nothing may crash, hang or
// trip a sanitizer; a reading, if there is one, has its steal within its total.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "kiloservo/runtime/host_steal.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const auto times = kiloservo::runtime::parse_cpu_times(text);
  if (times && times->steal > times->total) std::abort();
  (void)kiloservo::runtime::steal_pct(times, times);
  return 0;
}
