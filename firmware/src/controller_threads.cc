#include "ioct/firmware/controller_threads.h"

#include <algorithm>
#include <cstdio>
#include <future>
#include <utility>

#include "ioct/hal/realtime.h"
#include "ioct/proto/check.h"

namespace ioct::firmware {

ControllerThreads::ControllerThreads(CyclicLoop& loop, SafetyIoPoller* poller,
                                     ControllerThreadsOptions options)
    : loop_(loop), poller_(poller), options_(std::move(options)) {
  IOCT_CHECK(options_.rt_priority >= 0 && options_.rt_priority <= 99,
             "rt_priority = " + std::to_string(options_.rt_priority) + "; accepted: 0 (none) .. 99");
}

ControllerThreads::~ControllerThreads() {
  IOCT_CHECK(!cyclic_.joinable() && !io_.joinable(),
             "ControllerThreads destroyed while its threads run: set stop and Join() first");
}

void ControllerThreads::Log(const std::string& text) const {
  if (options_.log) {
    options_.log("warning", text);
  } else {
    std::fprintf(stderr, "warning: %s\n", text.c_str());
  }
}

ioct::drivers::DriverStatus ControllerThreads::Start(const std::atomic<bool>& stop) {
  IOCT_CHECK(!cyclic_.joinable(), "ControllerThreads::Start called twice");
  std::promise<ioct::drivers::DriverStatus> started_promise;
  std::future<ioct::drivers::DriverStatus> started = started_promise.get_future();
  cyclic_ = std::thread([this, &stop, &started_promise] {
    if (options_.rt_priority > 0) {
      const hal::RealtimeStatus realtime = hal::EnableRealtime(options_.rt_priority);
      if (!realtime.warning.empty()) Log("real-time: " + realtime.warning);
    }
    ioct::drivers::DriverStatus status =
        options_.start_drives ? options_.start_drives() : ioct::drivers::DriverStatus::Ok();
    const bool ok = status.ok();
    started_promise.set_value(std::move(status));  // the promise is not touched after this
    if (!ok) return;
    loop_.Run(stop);
    if (options_.release_drives) options_.release_drives();
  });
  ioct::drivers::DriverStatus status = started.get();
  if (!status.ok()) {
    cyclic_.join();
    return status;
  }
  if (poller_ != nullptr) {
    io_ = std::thread([this, &stop] {
      if (options_.rt_priority > 0) {
        const hal::RealtimeStatus realtime = hal::EnableRealtime(std::max(1, options_.rt_priority - 1));
        if (!realtime.warning.empty()) Log("safety I/O thread real-time: " + realtime.warning);
      }
      poller_->Run(stop);
    });
  }
  return status;
}

void ControllerThreads::Join() {
  if (cyclic_.joinable()) cyclic_.join();
  if (io_.joinable()) io_.join();
}

}  // namespace ioct::firmware
