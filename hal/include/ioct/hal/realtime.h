#pragma once
/// @file Real-time scheduling for a cyclic thread: SCHED_FIFO at a priority and all memory locked, with a
/// clear account of what the system refused. Used by the controller's cyclic thread and by the drive
/// simulator's step loop (simulated drives stand in for drives with processors of their own).

#include <cstddef>
#include <string>

namespace ioct::hal {

/// What EnableRealtime obtained.
struct RealtimeStatus {
  bool memory_locked = false;    ///< mlockall(MCL_CURRENT | MCL_FUTURE) succeeded
  bool fifo_scheduling = false;  ///< the calling thread runs SCHED_FIFO at the requested priority
  std::string warning;           ///< empty when both were granted; otherwise what is missing and why
};

/// For the calling thread: locks all memory, pre-faults `stack_bytes` of stack and switches to
/// SCHED_FIFO at `priority` (1..99). Never fails hard: without CAP_SYS_NICE / CAP_IPC_LOCK (a normal
/// user, a container) the thread still runs, with worse jitter, and the warning says so.
RealtimeStatus EnableRealtime(int priority, std::size_t stack_bytes = 256 * 1024);

}  // namespace ioct::hal
