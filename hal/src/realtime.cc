#include "ioct/hal/realtime.h"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstring>
#include <string>

namespace ioct::hal {
namespace {

// Touches `bytes` of stack so the pages are mapped (and locked) before the first tick.
[[gnu::noinline]] void PrefaultStack(std::size_t bytes) {
  constexpr std::size_t kChunk = 4096;
  unsigned char buffer[kChunk];
  std::memset(buffer, 0, sizeof buffer);
  asm volatile("" : : "r"(buffer) : "memory");  // keep the writes
  if (bytes > kChunk) PrefaultStack(bytes - kChunk);
}

}  // namespace

RealtimeStatus EnableRealtime(int priority, std::size_t stack_bytes) {
  RealtimeStatus status;
  if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
    status.memory_locked = true;
  } else {
    status.warning += std::string("mlockall failed (") + std::strerror(errno) +
                      "): pages may be swapped or faulted in during ticks; ";
  }
  PrefaultStack(stack_bytes);
  sched_param param{};
  param.sched_priority = priority;
  const int result = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
  if (result == 0) {
    status.fifo_scheduling = true;
  } else {
    status.warning += std::string("SCHED_FIFO priority ") + std::to_string(priority) + " refused (" +
                      std::strerror(result) +
                      "): the thread runs under SCHED_OTHER with higher jitter (grant CAP_SYS_NICE to the "
                      "program, e.g. setcap cap_sys_nice,cap_ipc_lock+ep PROGRAM, or run as root)";
  }
  return status;
}

}  // namespace ioct::hal
