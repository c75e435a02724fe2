#pragma once
/// @file ControllerThreads: starts and joins the controller's cyclic (real-time) thread and its safety
/// I/O thread, the way ioct-controller runs them, so that the process and the tests that run both
/// threads at once (tests/firmware/controller_threads_test.cc, also under TSan) start the same code.
///
///   cyclic thread: real-time priority -> start the drives -> CyclicLoop::Run until stop -> release them
///   I/O thread:    real-time priority one below -> SafetyIoPoller::Run until stop
///
/// The cyclic thread owns the drives from their start-up to their release (the drives supervise the
/// controller's heartbeat, and only this thread sends it). The I/O thread starts only once the drives
/// have started: samples taken during a start-up of seconds would fill the safety queue and reach the
/// first tick stale. The communication thread (HostLink) is the caller's.

#include <atomic>
#include <functional>
#include <string>
#include <thread>

#include "ioct/drivers/driver_status.h"
#include "ioct/firmware/cyclic_loop.h"
#include "ioct/firmware/safety_io_poller.h"

namespace ioct::firmware {

struct ControllerThreadsOptions {
  /// SCHED_FIFO priority of the cyclic thread, 1..99; the I/O thread asks for one below it (at least 1:
  /// its samples go stale after safety_io_max_age, so a starved I/O thread stops the robot with
  /// IO_LOST). 0: neither thread asks for real time nor locks memory (unit tests; under a sanitizer
  /// mlockall would try to lock its shadow memory).
  int rt_priority = 80;
  /// The drives' start-up, on the cyclic thread before its loop (e.g. CanopenJointBus::Start). Not ok:
  /// the loop does not run and no I/O thread starts. Empty: nothing to start.
  std::function<ioct::drivers::DriverStatus()> start_drives;
  /// The drives' release, on the cyclic thread after its loop stopped (e.g. CanopenJointBus::Shutdown).
  std::function<void()> release_drives;
  /// Where warnings go (level "warning", text without the program name), e.g. what real time the system
  /// refused. Empty: stderr.
  std::function<void(const char* level, const std::string& text)> log;
};

/// Thread safety: Start() and Join() from one (the main) thread.
class ControllerThreads {
 public:
  /// `loop`, its controller and clock, and `poller` (nullptr: no safety I/O module, the controller runs
  /// with SafetyIoSource::kSimulated) must outlive this. Checks rt_priority is 0..99.
  ControllerThreads(CyclicLoop& loop, SafetyIoPoller* poller, ControllerThreadsOptions options);
  /// Checks that the threads were joined (as std::thread would terminate; an always-on check naming it).
  ~ControllerThreads();
  ControllerThreads(const ControllerThreads&) = delete;
  ControllerThreads& operator=(const ControllerThreads&) = delete;

  /// Starts the cyclic thread and waits for start_drives' result; when it is ok, starts the I/O thread
  /// (with a poller). Both run until `stop` (checked every tick and every poll), which must outlive them.
  /// Returns start_drives' status; not ok: the cyclic thread has ended and nothing runs. Call once.
  ioct::drivers::DriverStatus Start(const std::atomic<bool>& stop);
  /// Waits for both threads to end (set `stop` first). The loop's statistics are readable after it.
  void Join();

 private:
  void Log(const std::string& text) const;

  CyclicLoop& loop_;
  SafetyIoPoller* poller_;
  ControllerThreadsOptions options_;
  std::thread cyclic_;
  std::thread io_;
};

}  // namespace ioct::firmware
