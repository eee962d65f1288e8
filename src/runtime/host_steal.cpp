// SPDX-License-Identifier: MIT
#include "kiloservo/runtime/host_steal.hpp"

#include <algorithm>
#include <fstream>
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
  constexpr std::uint64_t kLimit = std::uint64_t{1} << 63;
  CpuTimes times;
  std::size_t i = 0;
  for (int field = 0; field < 8; ++field) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    if (i == line.size() || line[i] < '0' || line[i] > '9') return std::nullopt;
    std::uint64_t value = 0;
    for (; i < line.size() && line[i] >= '0' && line[i] <= '9'; ++i) {
      const auto digit = static_cast<std::uint64_t>(line[i] - '0');
      if (value > (kLimit - 1 - digit) / 10) return std::nullopt;
      value = 10 * value + digit;
    }
    if (i < line.size() && line[i] != ' ' && line[i] != '\t' && line[i] != '\r') {
      return std::nullopt;
    }
    if (times.total > kLimit - 1 - value) return std::nullopt;
    times.total += value;
    if (field == 7) times.steal = value;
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
