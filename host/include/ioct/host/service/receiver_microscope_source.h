#pragma once
/// @file The host service's MicroscopeSource (devices.h) over the microscope receiver
/// (host/microscope_receiver.h, bscan.proto): the next volume the receiver assembles whose first B-scan
/// was acquired at or after the time its owner names (the end of the robot's last motion). Used by the
/// demo's process bench and by ioct-hostd against a real microscope. It owns the receiver, which listens
/// and takes a restarted microscope's stream by itself.
///
/// Times: the receiver compares the microscope's acquisition_time_ns with the host's steady clock
/// (microscope_receiver.h: one machine, or a microscope clock in step with it).

#include <chrono>
#include <functional>
#include <memory>
#include <string>

#include "ioct/host/microscope_receiver.h"
#include "ioct/host/service/devices.h"

namespace ioct::host::service {

class ReceiverMicroscopeSource final : public MicroscopeSource {
 public:
  using Clock = std::chrono::steady_clock;
  /// `receiver` must not be null. `not_before` (called on every Acquire) gives the earliest acquisition
  /// time a volume may have (e.g. the end of the robot's last motion); empty: any volume. `timeout`:
  /// how long Acquire waits, >= 1 ms. Throws std::invalid_argument otherwise.
  ReceiverMicroscopeSource(std::unique_ptr<ioct::host::MicroscopeReceiver> receiver,
                           std::chrono::milliseconds timeout, std::function<Clock::time_point()> not_before);

  /// The next volume acquired at or after not_before() (with the receiver's projection when `projection`
  /// is not null); false with why ("microscope: " and the link's reason, e.g. a timeout) otherwise.
  bool Acquire(ioct::host::Volume* volume, ioct::host::AxialProjection* projection,
               std::string* why) override;

  /// The last volume's id, time and lost B-scans (after a successful Acquire).
  const ioct::host::AssembledVolumeInfo& last_info() const { return info_; }
  ioct::host::MicroscopeReceiver& receiver() { return *receiver_; }
  const ioct::host::MicroscopeReceiver& receiver() const { return *receiver_; }

 private:
  std::unique_ptr<ioct::host::MicroscopeReceiver> receiver_;
  std::chrono::milliseconds timeout_;
  std::function<Clock::time_point()> not_before_;
  ioct::host::AssembledVolumeInfo info_;
  ioct::host::AxialProjection scratch_projection_;
};

}  // namespace ioct::host::service
