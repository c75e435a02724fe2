#pragma once
/// @file SdoClient: the CiA 301 SDO client (7.2.4): expedited and segmented upload (read) and download
/// (write) to one node's default SDO server (requests on 0x600 + node, responses on 0x580 + node).
/// Blocking with a timeout per response: for start-up configuration, bring-up tools and homing, never
/// for the controller's cyclic path. Server aborts come back as DriverCode::kSdoAbort with the CiA 301
/// abort code and text; on a timeout or a protocol violation the client sends an abort itself.

#include <chrono>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "ioct/drivers/canopen.h"
#include "ioct/drivers/driver_status.h"
#include "ioct/hal/can_bus.h"
#include "ioct/hal/clock.h"

namespace ioct::drivers {

struct SdoClientOptions {
  /// Time to wait for each server response; CiA 301 leaves it to the application. 1..60000 ms.
  std::chrono::milliseconds response_timeout{200};
  /// Largest upload accepted, in bytes (segmented transfers of larger objects abort). 1..65536.
  std::size_t max_upload_bytes = 4096;
  /// Throws std::invalid_argument naming the field and its accepted range.
  void Validate() const;
};

/// Thread safety: not thread-safe; uses the bus's Receive, so no other thread may receive meanwhile.
class SdoClient {
 public:
  /// Frames received while waiting that are not this transfer's response (heartbeats, EMCY, PDOs).
  using FrameHandler = std::function<void(const hal::CanFrame&)>;
  /// Work that must go on while the client blocks (a master's heartbeat), called with the clock's now.
  using WaitHandler = std::function<void(hal::TimePoint)>;

  /// Throws std::invalid_argument for a node id outside 1..127 or invalid options.
  SdoClient(hal::CanBus& bus, const hal::Clock& clock, std::uint8_t node_id, SdoClientOptions options = {});

  /// Reads an object (expedited or segmented, as the server chooses) into `value`.
  DriverStatus Upload(ObjectAddress address, std::vector<std::uint8_t>& value);
  /// Writes an object: expedited for 1..4 bytes, segmented above. Precondition: !value.empty().
  DriverStatus Download(ObjectAddress address, std::span<const std::uint8_t> value);

  /// Typed reads: fail with kProtocol when the server's size differs from the type's.
  DriverStatus ReadU8(ObjectAddress address, std::uint8_t& value);
  DriverStatus ReadU16(ObjectAddress address, std::uint16_t& value);
  DriverStatus ReadU32(ObjectAddress address, std::uint32_t& value);
  DriverStatus ReadI8(ObjectAddress address, std::int8_t& value);
  DriverStatus ReadI16(ObjectAddress address, std::int16_t& value);
  DriverStatus ReadI32(ObjectAddress address, std::int32_t& value);
  /// Typed writes (expedited, size indicated).
  DriverStatus WriteU8(ObjectAddress address, std::uint8_t value);
  DriverStatus WriteU16(ObjectAddress address, std::uint16_t value);
  DriverStatus WriteU32(ObjectAddress address, std::uint32_t value);
  DriverStatus WriteI8(ObjectAddress address, std::int8_t value);
  DriverStatus WriteI16(ObjectAddress address, std::int16_t value);
  DriverStatus WriteI32(ObjectAddress address, std::int32_t value);

  /// Where frames that are not this client's responses go while it waits (default: dropped).
  void SetUnmatchedFrameHandler(FrameHandler handler) { unmatched_ = std::move(handler); }
  /// Calls `handler(now)` before each request and, while waiting for a response, at least every
  /// `interval` (> 0, checked) and after every frame that is not the response: the client then waits in
  /// slices of at most `interval`, the response timeout unchanged. A start-up that blocks for seconds
  /// keeps producing the master's heartbeat this way, so supervising drives do not stop.
  void SetWaitHandler(WaitHandler handler, std::chrono::microseconds interval);
  std::uint8_t node_id() const { return node_id_; }
  const SdoClientOptions& options() const { return options_; }

 private:
  DriverStatus Request(const hal::CanFrame& request, hal::CanFrame& response, const char* transfer,
                       ObjectAddress address);
  void SendAbort(ObjectAddress address, std::uint32_t abort_code);

  hal::CanBus& bus_;
  const hal::Clock& clock_;
  std::uint8_t node_id_;
  SdoClientOptions options_;
  void CallWaitHandler();

  FrameHandler unmatched_;
  WaitHandler wait_handler_;
  std::chrono::microseconds wait_interval_{0};
};

}  // namespace ioct::drivers
