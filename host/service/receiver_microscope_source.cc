#include "ioct/host/service/receiver_microscope_source.h"

#include <stdexcept>

namespace ioct::host::service {

ReceiverMicroscopeSource::ReceiverMicroscopeSource(std::unique_ptr<ioct::host::MicroscopeReceiver> receiver,
                                                   std::chrono::milliseconds timeout,
                                                   std::function<Clock::time_point()> not_before)
    : receiver_(std::move(receiver)), timeout_(timeout), not_before_(std::move(not_before)) {
  if (!receiver_) throw std::invalid_argument("ReceiverMicroscopeSource: receiver is null");
  if (timeout_.count() < 1)
    throw std::invalid_argument("ReceiverMicroscopeSource: timeout = " + std::to_string(timeout_.count()) +
                                " ms; accepted: >= 1 ms");
}

bool ReceiverMicroscopeSource::Acquire(ioct::host::Volume* volume, ioct::host::AxialProjection* projection,
                                       std::string* why) {
  const Clock::time_point not_before = not_before_ ? not_before_() : Clock::time_point{};
  // The receiver always hands out a projection with the volume; without a caller's, it goes to scratch_.
  const ioct::proto::LinkStatus got = receiver_->WaitForVolume(
      not_before, timeout_, volume, projection != nullptr ? projection : &scratch_projection_, &info_);
  if (!got.ok()) {
    *why = "microscope: " + got.ToString();
    return false;
  }
  return true;
}

}  // namespace ioct::host::service
