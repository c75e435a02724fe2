#include "ioct/firmware/cyclic_loop.h"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstring>
#include <string>

#include "ioct/proto/check.h"

namespace ioct::firmware {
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
                      "): the cyclic thread runs under SCHED_OTHER with higher jitter (grant CAP_SYS_NICE, "
                      "e.g. setcap cap_sys_nice,cap_ipc_lock+ep ioct-controller, or run as root)";
  }
  return status;
}

CyclicLoop::CyclicLoop(hal::Clock& clock, MotionController& controller, std::chrono::microseconds period)
    : clock_(clock), controller_(controller), period_(period) {
  IOCT_CHECK(period.count() > 0, "period_us = " + std::to_string(period.count()));
}

void CyclicLoop::Step() {
  if (!started_) {
    next_deadline_ = clock_.Now() + period_;
    started_ = true;
  }
  clock_.SleepUntil(next_deadline_);
  const hal::TimePoint start = clock_.Now();
  statistics_.wakeup_latency.Record(start - next_deadline_);
  if (previous_start_ != hal::TimePoint{}) {
    const std::chrono::nanoseconds interval = start - previous_start_;
    statistics_.period_jitter.Record(interval > period_ ? interval - period_ : period_ - interval);
  }
  previous_start_ = start;
  controller_.Tick(start);
  const hal::TimePoint end = clock_.Now();
  statistics_.compute.Record(end - start);
  next_deadline_ += period_;
  if (end > next_deadline_) {
    ++statistics_.overruns;
    // Skip the deadlines already missed: the next tick starts on the grid, not in a burst.
    const auto missed = (end - next_deadline_) / period_ + 1;
    next_deadline_ += missed * period_;
  }
}

void CyclicLoop::Run(const std::atomic<bool>& stop) {
  while (!stop.load(std::memory_order_relaxed)) Step();
}

void CyclicLoop::RunTicks(std::uint64_t ticks) {
  for (std::uint64_t i = 0; i < ticks; ++i) Step();
}

}  // namespace ioct::firmware
