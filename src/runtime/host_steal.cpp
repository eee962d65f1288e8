// SPDX-License-Identifier: MIT
#include "kiloservo/runtime/host_steal.hpp"

#include <algorithm>
#include <charconv>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>

namespace kiloservo::runtime {

std::optional<CpuTimes> parse_cpu_times(std::string_view proc_stat) noexcept {
  // The first line that is "cpu" followed by a blank: the sum over the CPUs ("cpu0" is one).
  std::string_view line;
  for (std::size_t at = 0; at < proc_stat.size();) {
    const std::size_t end = std::min(proc_stat.find('\n', at), proc_stat.size());
    const std::string_view l = proc_stat.substr(at, end - at);
    if (l.size() > 3 && l.substr(0, 3) == "cpu" && (l[3] == ' ' || l[3] == '\t')) {
      line = l.substr(3);
      break;
    }
    at = end + 1;
  }
  if (line.empty()) return std::nullopt;
  CpuTimes times;
  const char* p = line.data();
  const char* const end = line.data() + line.size();
  for (int field = 0; field < 8; ++field) {
    while (p != end && (*p == ' ' || *p == '\t')) ++p;
    std::uint64_t value = 0;
    const auto [next, ec] = std::from_chars(p, end, value);  // digits only: no sign, no blank
    if (ec != std::errc{}) return std::nullopt;
    if (next != end && *next != ' ' && *next != '\t' && *next != '\r') return std::nullopt;
    if (value > std::numeric_limits<std::uint64_t>::max() - times.total) return std::nullopt;
    times.total += value;
    if (field == 7) times.steal = value;
    p = next;
  }
  return times;
}

std::optional<CpuTimes> read_cpu_times() {
  std::ifstream in("/proc/stat");
  if (!in) return std::nullopt;
  std::ostringstream text;
  text << in.rdbuf();
  return parse_cpu_times(text.str());
}

std::optional<double> steal_pct(const std::optional<CpuTimes>& before,
                                const std::optional<CpuTimes>& after) noexcept {
  if (!before || !after || after->total <= before->total || after->steal < before->steal) {
    return std::nullopt;
  }
  return 100.0 * static_cast<double>(after->steal - before->steal) /
         static_cast<double>(after->total - before->total);
}

}  // namespace kiloservo::runtime
