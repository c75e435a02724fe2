#pragma once
/// @file SdoServer: the CiA 301 default SDO server of one simulated node (expedited and segmented
/// upload and download) on top of an ObjectDictionary. One transfer at a time, as the standard's
/// default SDO.

#include <cstdint>
#include <optional>
#include <vector>

#include "ioct/hal/can_frame.h"
#include "object_dictionary.h"

namespace ioct::tools {

class SdoServer {
 public:
  SdoServer(ObjectDictionary& dictionary, std::uint8_t node_id)
      : dictionary_(dictionary), node_id_(node_id) {}
  /// Handles one request (COB-ID 0x600 + node) and returns the response, if any (none for an abort).
  std::optional<hal::CanFrame> OnRequest(const hal::CanFrame& request);
  /// Forgets a transfer in progress (NMT reset).
  void Reset() { state_ = State::kIdle; }

 private:
  enum class State { kIdle, kUploading, kDownloading };
  hal::CanFrame Response(std::uint8_t byte0) const;
  hal::CanFrame Abort(std::uint16_t index, std::uint8_t sub, std::uint32_t code);

  ObjectDictionary& dictionary_;
  std::uint8_t node_id_;
  State state_ = State::kIdle;
  std::uint16_t index_ = 0;
  std::uint8_t sub_ = 0;
  bool toggle_ = false;
  std::vector<std::uint8_t> buffer_;
  std::size_t offset_ = 0;
  std::uint32_t expected_size_ = 0;
};

}  // namespace ioct::tools
