// SPDX-License-Identifier: MIT
// Real-time settings of the loop thread: SCHED_FIFO priority, CPU affinity, locked memory. Each
// is optional; one the system does not permit (no CAP_SYS_NICE, a CPU that does not exist,
// RLIMIT_MEMLOCK) gives a warning that says what was refused and how to permit it, and the loop
// runs on without it.
#pragma once

#include <string>
#include <vector>

namespace kiloservo::runtime {

struct RealtimeSettings {
  int fifo_priority = 0;     // 1..99: SCHED_FIFO at this priority; 0: the normal scheduler
  int cpu = -1;              // pin the loop thread to this CPU; negative: no affinity
  bool lock_memory = false;  // mlockall(MCL_CURRENT | MCL_FUTURE)
};

struct RealtimeReport {
  std::vector<std::string> active;    // what took effect
  std::vector<std::string> warnings;  // what was refused, and why
};

// Applies `settings` to the calling thread (memory locking: to the process).
RealtimeReport apply_realtime(const RealtimeSettings& settings);

}  // namespace kiloservo::runtime
