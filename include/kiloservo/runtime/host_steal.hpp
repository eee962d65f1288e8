// SPDX-License-Identifier: MIT
// The CPU time the hypervisor took from this machine ("steal" in the kernel's accounting): on a
// virtual machine, the reason a thread that runs SCHED_FIFO on a CPU of its own still waits
// milliseconds for it. Read from /proc/stat's "cpu" line before and after a run, its share of
// all the CPU time in between. Set-up code: it reads a file, and is not for the loop.
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>

namespace kiloservo::runtime {

struct CpuTimes {
  std::uint64_t steal = 0;  // clock ticks, all CPUs
  std::uint64_t total = 0;  // user, nice, system, idle, iowait, irq, softirq and steal
};

// The "cpu" line of /proc/stat's text: nullopt if there is none, or it has fewer than the eight
// values (kernels before 2.6.11 have no steal), or one is not a decimal number, or they do not
// sum within 64 bits.
[[nodiscard]] std::optional<CpuTimes> parse_cpu_times(std::string_view proc_stat) noexcept;

// This machine's now; nullopt where /proc/stat cannot be read or parsed.
[[nodiscard]] std::optional<CpuTimes> read_cpu_times();

// Steal between two readings in % of all CPU time; nullopt if either is missing, no time
// passed, or the counters went back.
[[nodiscard]] std::optional<double> steal_pct(const std::optional<CpuTimes>& before,
                                              const std::optional<CpuTimes>& after) noexcept;

}  // namespace kiloservo::runtime
