// SPDX-License-Identifier: MIT
#include "kiloservo/runtime/realtime.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace kiloservo::runtime {

RealtimeReport apply_realtime(const RealtimeSettings& s) {
  RealtimeReport r;
  if (s.lock_memory) {
    if (::mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      r.active.emplace_back("memory locked (mlockall)");
    } else {
      r.warnings.push_back(std::string("memory not locked: mlockall: ") + std::strerror(errno) +
                           " (raise RLIMIT_MEMLOCK, e.g. `ulimit -l unlimited`, or grant "
                           "CAP_IPC_LOCK)");
    }
  }
  if (s.cpu >= 0) {
    const long n = ::sysconf(_SC_NPROCESSORS_ONLN);
    if (s.cpu >= n) {
      r.warnings.push_back("no CPU affinity: CPU " + std::to_string(s.cpu) + " does not exist (" +
                           std::to_string(n) + " online)");
    } else {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(static_cast<std::size_t>(s.cpu), &set);
      const int e = ::pthread_setaffinity_np(::pthread_self(), sizeof(set), &set);
      if (e == 0) {
        r.active.push_back("loop thread on CPU " + std::to_string(s.cpu));
      } else {
        r.warnings.push_back("no CPU affinity: pthread_setaffinity_np: " +
                             std::string(std::strerror(e)));
      }
    }
  }
  if (s.fifo_priority > 0) {
    sched_param p{};
    p.sched_priority = s.fifo_priority;
    const int e = ::pthread_setschedparam(::pthread_self(), SCHED_FIFO, &p);
    if (e == 0) {
      r.active.push_back("SCHED_FIFO priority " + std::to_string(s.fifo_priority));
    } else {
      r.warnings.push_back("normal scheduler: SCHED_FIFO priority " +
                           std::to_string(s.fifo_priority) + " refused: " + std::strerror(e) +
                           " (run with CAP_SYS_NICE or an rtprio limit in "
                           "/etc/security/limits.conf)");
    }
  }
  return r;
}

}  // namespace kiloservo::runtime
