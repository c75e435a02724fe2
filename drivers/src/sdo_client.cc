#include "ioct/drivers/sdo_client.h"

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <string>

#include "ioct/drivers/sdo_abort.h"
#include "ioct/proto/check.h"

namespace ioct::drivers {
namespace {

// Command specifiers (CiA 301 7.2.4.3): client ccs in bits 5-7 of byte 0, server scs likewise.
constexpr std::uint8_t kCcsDownloadSegment = 0;
constexpr std::uint8_t kCcsInitiateDownload = 1;
constexpr std::uint8_t kCcsInitiateUpload = 2;
constexpr std::uint8_t kCcsUploadSegment = 3;
constexpr std::uint8_t kCsAbort = 4;
constexpr std::uint8_t kScsUploadSegment = 0;
constexpr std::uint8_t kScsDownloadSegment = 1;
constexpr std::uint8_t kScsInitiateUpload = 2;
constexpr std::uint8_t kScsInitiateDownload = 3;

std::uint8_t Specifier(const hal::CanFrame& frame) { return frame.data[0] >> 5; }

hal::CanFrame RequestFrame(std::uint8_t node_id, std::uint8_t byte0, ObjectAddress address) {
  hal::CanFrame frame;
  frame.id = cob::kSdoRx + node_id;
  frame.dlc = 8;
  frame.data[0] = byte0;
  WriteU16(&frame.data[1], address.index);
  frame.data[3] = address.subindex;
  return frame;
}

bool SameAddress(const hal::CanFrame& response, ObjectAddress address) {
  return ReadU16(&response.data[1]) == address.index && response.data[3] == address.subindex;
}

template <typename T>
DriverStatus ReadTyped(SdoClient& client, ObjectAddress address, T& value) {
  std::vector<std::uint8_t> bytes;
  DriverStatus status = client.Upload(address, bytes);
  if (!status.ok()) return status;
  if (bytes.size() != sizeof(T)) {
    return DriverStatus::Format(DriverCode::kProtocol,
                                "node %u SDO upload 0x%04X:%02X: %zu bytes, expected %zu", client.node_id(),
                                address.index, address.subindex, bytes.size(), sizeof(T));
  }
  std::uint32_t raw = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) raw |= static_cast<std::uint32_t>(bytes[i]) << (8 * i);
  value = static_cast<T>(raw);
  return DriverStatus::Ok();
}

template <typename T>
DriverStatus WriteTyped(SdoClient& client, ObjectAddress address, T value) {
  std::uint8_t bytes[sizeof(T)];
  const auto raw = static_cast<std::uint32_t>(value);
  for (std::size_t i = 0; i < sizeof(T); ++i) bytes[i] = static_cast<std::uint8_t>(raw >> (8 * i));
  return client.Download(address, std::span<const std::uint8_t>(bytes, sizeof(T)));
}

}  // namespace

void SdoClientOptions::Validate() const {
  if (response_timeout.count() < 1 || response_timeout.count() > 60000) {
    throw std::invalid_argument("SdoClientOptions: response_timeout " +
                                std::to_string(response_timeout.count()) + " ms outside 1..60000 ms");
  }
  if (max_upload_bytes < 1 || max_upload_bytes > 65536) {
    throw std::invalid_argument("SdoClientOptions: max_upload_bytes " + std::to_string(max_upload_bytes) +
                                " outside 1..65536");
  }
}

SdoClient::SdoClient(hal::CanBus& bus, const hal::Clock& clock, std::uint8_t node_id,
                     SdoClientOptions options)
    : bus_(bus), clock_(clock), node_id_(node_id), options_(options) {
  if (!ValidNodeId(node_id)) {
    throw std::invalid_argument("SdoClient: node id " + std::to_string(node_id) + " outside 1..127");
  }
  options_.Validate();
}

void SdoClient::SendAbort(ObjectAddress address, std::uint32_t abort_code) {
  hal::CanFrame frame = RequestFrame(node_id_, kCsAbort << 5, address);
  drivers::WriteU32(&frame.data[4], abort_code);
  (void)bus_.Send(frame);  // best effort: the transfer has failed already
}

void SdoClient::SetWaitHandler(WaitHandler handler, std::chrono::microseconds interval) {
  IOCT_CHECK(interval.count() > 0,
             "SdoClient::SetWaitHandler: interval " + std::to_string(interval.count()) + " us must be > 0");
  wait_handler_ = std::move(handler);
  wait_interval_ = interval;
}

void SdoClient::CallWaitHandler() {
  if (wait_handler_) wait_handler_(clock_.Now());
}

DriverStatus SdoClient::Request(const hal::CanFrame& request, hal::CanFrame& response, const char* transfer,
                                ObjectAddress address) {
  CallWaitHandler();
  if (const hal::HalStatus sent = bus_.Send(request); !sent.ok()) {
    return DriverStatus::FromHal(sent, "SDO request send");
  }
  const hal::TimePoint deadline = clock_.Now() + options_.response_timeout;
  const std::uint32_t response_id = cob::kSdoTx + node_id_;
  // With a wait handler the wait is cut into slices; their number is bounded as well as the time, so a
  // bus that returns at once (a mock) with a clock that stands still cannot keep the client here.
  const std::int64_t max_slices =
      wait_handler_ ? options_.response_timeout / wait_interval_ + 2 : std::int64_t{1};
  std::int64_t slices = 0;
  while (true) {
    const auto remaining =
        std::max(std::chrono::duration_cast<std::chrono::microseconds>(deadline - clock_.Now()),
                 std::chrono::microseconds(0));
    const auto wait = wait_handler_ ? std::min(remaining, wait_interval_) : remaining;
    hal::CanFrame frame;
    const hal::HalStatus received = bus_.Receive(frame, wait);
    if (received.code() == hal::HalCode::kTimeout && wait_handler_ && ++slices < max_slices &&
        clock_.Now() < deadline) {
      CallWaitHandler();
      continue;
    }
    if (received.code() == hal::HalCode::kTimeout ||
        (received.ok() && clock_.Now() > deadline && frame.id != response_id)) {
      SendAbort(address, sdo_abort::kTimeout);
      return DriverStatus::Format(
          DriverCode::kTimeout, "node %u SDO %s 0x%04X:%02X: no response within %lld ms", node_id_, transfer,
          address.index, address.subindex, static_cast<long long>(options_.response_timeout.count()));
    }
    if (!received.ok()) {
      if (received.code() == hal::HalCode::kMalformed) continue;  // foreign junk on the bus
      return DriverStatus::FromHal(received, "SDO response receive");
    }
    if (frame.id != response_id || frame.extended || frame.remote || frame.error) {
      if (unmatched_) unmatched_(frame);
      CallWaitHandler();
      continue;
    }
    if (frame.dlc < 8) {
      SendAbort(address, sdo_abort::kUnknownCommand);
      return DriverStatus::Format(DriverCode::kProtocol,
                                  "node %u SDO %s 0x%04X:%02X: response of %u bytes (8 expected)", node_id_,
                                  transfer, address.index, address.subindex, frame.dlc);
    }
    if (Specifier(frame) == kCsAbort) {
      return DriverStatus::SdoAbort(node_id_, transfer, address.index, address.subindex,
                                    drivers::ReadU32(&frame.data[4]));
    }
    response = frame;
    return DriverStatus::Ok();
  }
}

DriverStatus SdoClient::Upload(ObjectAddress address, std::vector<std::uint8_t>& value) {
  hal::CanFrame response;
  DriverStatus status =
      Request(RequestFrame(node_id_, kCcsInitiateUpload << 5, address), response, "upload", address);
  if (!status.ok()) return status;
  const auto protocol_error = [&](const char* what) {
    SendAbort(address, sdo_abort::kUnknownCommand);
    return DriverStatus::Format(DriverCode::kProtocol, "node %u SDO upload 0x%04X:%02X: %s (byte 0 = 0x%02X)",
                                node_id_, address.index, address.subindex, what, response.data[0]);
  };
  if (Specifier(response) != kScsInitiateUpload) return protocol_error("unexpected server command specifier");
  if (!SameAddress(response, address)) return protocol_error("response for another object");
  const bool expedited = response.data[0] & 0x02;
  const bool size_indicated = response.data[0] & 0x01;
  value.clear();
  if (expedited) {
    const int unused = size_indicated ? (response.data[0] >> 2) & 0x03 : 0;
    value.assign(response.data.begin() + 4, response.data.begin() + 8 - unused);
    return DriverStatus::Ok();
  }
  const std::uint32_t announced = size_indicated ? drivers::ReadU32(&response.data[4]) : 0;
  if (announced > options_.max_upload_bytes) {
    SendAbort(address, sdo_abort::kOutOfMemory);
    return DriverStatus::Format(
        DriverCode::kProtocol, "node %u SDO upload 0x%04X:%02X: %u bytes exceed the %zu-byte limit", node_id_,
        address.index, address.subindex, announced, options_.max_upload_bytes);
  }
  bool toggle = false;
  while (true) {
    status = Request(
        RequestFrame(node_id_, static_cast<std::uint8_t>(kCcsUploadSegment << 5 | toggle << 4), address),
        response, "upload", address);
    if (!status.ok()) return status;
    if (Specifier(response) != kScsUploadSegment) return protocol_error("unexpected segment specifier");
    if (static_cast<bool>(response.data[0] & 0x10) != toggle) {
      SendAbort(address, sdo_abort::kToggleBit);
      return DriverStatus::Format(DriverCode::kProtocol,
                                  "node %u SDO upload 0x%04X:%02X: toggle bit not alternated", node_id_,
                                  address.index, address.subindex);
    }
    const int unused = (response.data[0] >> 1) & 0x07;
    const bool last = response.data[0] & 0x01;
    value.insert(value.end(), response.data.begin() + 1, response.data.begin() + 8 - unused);
    if (value.size() > options_.max_upload_bytes) {
      SendAbort(address, sdo_abort::kOutOfMemory);
      return DriverStatus::Format(DriverCode::kProtocol,
                                  "node %u SDO upload 0x%04X:%02X: more than %zu bytes", node_id_,
                                  address.index, address.subindex, options_.max_upload_bytes);
    }
    if (last) break;
    toggle = !toggle;
  }
  if (size_indicated && value.size() != announced) {
    return DriverStatus::Format(DriverCode::kProtocol,
                                "node %u SDO upload 0x%04X:%02X: %zu bytes, %u announced", node_id_,
                                address.index, address.subindex, value.size(), announced);
  }
  return DriverStatus::Ok();
}

DriverStatus SdoClient::Download(ObjectAddress address, std::span<const std::uint8_t> value) {
  IOCT_CHECK(!value.empty(), "SdoClient::Download: empty value");
  hal::CanFrame response;
  const auto protocol_error = [&](const char* what) {
    SendAbort(address, sdo_abort::kUnknownCommand);
    return DriverStatus::Format(DriverCode::kProtocol,
                                "node %u SDO download 0x%04X:%02X: %s (byte 0 = 0x%02X)", node_id_,
                                address.index, address.subindex, what, response.data[0]);
  };
  if (value.size() <= 4) {
    const auto unused = static_cast<std::uint8_t>(4 - value.size());
    hal::CanFrame request = RequestFrame(
        node_id_, static_cast<std::uint8_t>(kCcsInitiateDownload << 5 | unused << 2 | 0x03), address);
    std::copy(value.begin(), value.end(), request.data.begin() + 4);
    DriverStatus status = Request(request, response, "download", address);
    if (!status.ok()) return status;
    if (Specifier(response) != kScsInitiateDownload)
      return protocol_error("unexpected server command specifier");
    if (!SameAddress(response, address)) return protocol_error("response for another object");
    return DriverStatus::Ok();
  }
  hal::CanFrame request = RequestFrame(node_id_, kCcsInitiateDownload << 5 | 0x01, address);
  drivers::WriteU32(&request.data[4], static_cast<std::uint32_t>(value.size()));
  DriverStatus status = Request(request, response, "download", address);
  if (!status.ok()) return status;
  if (Specifier(response) != kScsInitiateDownload)
    return protocol_error("unexpected server command specifier");
  if (!SameAddress(response, address)) return protocol_error("response for another object");
  bool toggle = false;
  std::size_t offset = 0;
  while (offset < value.size()) {
    const std::size_t chunk = std::min<std::size_t>(7, value.size() - offset);
    const bool last = offset + chunk == value.size();
    hal::CanFrame segment;
    segment.id = cob::kSdoRx + node_id_;
    segment.dlc = 8;
    segment.data[0] =
        static_cast<std::uint8_t>(kCcsDownloadSegment << 5 | toggle << 4 | (7 - chunk) << 1 | (last ? 1 : 0));
    std::copy_n(value.begin() + static_cast<std::ptrdiff_t>(offset), chunk, segment.data.begin() + 1);
    status = Request(segment, response, "download", address);
    if (!status.ok()) return status;
    if (Specifier(response) != kScsDownloadSegment) return protocol_error("unexpected segment specifier");
    if (static_cast<bool>(response.data[0] & 0x10) != toggle) {
      SendAbort(address, sdo_abort::kToggleBit);
      return DriverStatus::Format(DriverCode::kProtocol,
                                  "node %u SDO download 0x%04X:%02X: toggle bit not alternated", node_id_,
                                  address.index, address.subindex);
    }
    offset += chunk;
    toggle = !toggle;
  }
  return DriverStatus::Ok();
}

DriverStatus SdoClient::ReadU8(ObjectAddress address, std::uint8_t& value) {
  return ReadTyped(*this, address, value);
}
DriverStatus SdoClient::ReadU16(ObjectAddress address, std::uint16_t& value) {
  return ReadTyped(*this, address, value);
}
DriverStatus SdoClient::ReadU32(ObjectAddress address, std::uint32_t& value) {
  return ReadTyped(*this, address, value);
}
DriverStatus SdoClient::ReadI8(ObjectAddress address, std::int8_t& value) {
  return ReadTyped(*this, address, value);
}
DriverStatus SdoClient::ReadI16(ObjectAddress address, std::int16_t& value) {
  return ReadTyped(*this, address, value);
}
DriverStatus SdoClient::ReadI32(ObjectAddress address, std::int32_t& value) {
  return ReadTyped(*this, address, value);
}
DriverStatus SdoClient::WriteU8(ObjectAddress address, std::uint8_t value) {
  return WriteTyped(*this, address, value);
}
DriverStatus SdoClient::WriteU16(ObjectAddress address, std::uint16_t value) {
  return WriteTyped(*this, address, value);
}
DriverStatus SdoClient::WriteU32(ObjectAddress address, std::uint32_t value) {
  return WriteTyped(*this, address, value);
}
DriverStatus SdoClient::WriteI8(ObjectAddress address, std::int8_t value) {
  return WriteTyped(*this, address, value);
}
DriverStatus SdoClient::WriteI16(ObjectAddress address, std::int16_t value) {
  return WriteTyped(*this, address, value);
}
DriverStatus SdoClient::WriteI32(ObjectAddress address, std::int32_t value) {
  return WriteTyped(*this, address, value);
}

}  // namespace ioct::drivers
