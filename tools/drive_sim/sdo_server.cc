#include "sdo_server.h"

#include <algorithm>

#include "ioct/drivers/sdo_abort.h"

namespace ioct::tools {

using drivers::ReadU16;
using drivers::ReadU32;
using drivers::WriteU16;
using drivers::WriteU32;
namespace abort_code = drivers::sdo_abort;

hal::CanFrame SdoServer::Response(std::uint8_t byte0) const {
  hal::CanFrame frame;
  frame.id = drivers::cob::kSdoTx + node_id_;
  frame.dlc = 8;
  frame.data[0] = byte0;
  WriteU16(&frame.data[1], index_);
  frame.data[3] = sub_;
  return frame;
}

hal::CanFrame SdoServer::Abort(std::uint16_t index, std::uint8_t sub, std::uint32_t code) {
  state_ = State::kIdle;
  hal::CanFrame frame;
  frame.id = drivers::cob::kSdoTx + node_id_;
  frame.dlc = 8;
  frame.data[0] = 0x80;
  WriteU16(&frame.data[1], index);
  frame.data[3] = sub;
  WriteU32(&frame.data[4], code);
  return frame;
}

std::optional<hal::CanFrame> SdoServer::OnRequest(const hal::CanFrame& request) {
  if (request.dlc < 8 || request.remote) return Abort(index_, sub_, abort_code::kUnknownCommand);
  const std::uint8_t byte0 = request.data[0];
  const std::uint8_t command = byte0 >> 5;
  const std::uint16_t index = ReadU16(&request.data[1]);
  const std::uint8_t sub = request.data[3];
  switch (command) {
    case 2: {  // initiate upload
      std::vector<std::uint8_t> value;
      if (const std::uint32_t code = dictionary_.Read(index, sub, value); code != 0)
        return Abort(index, sub, code);
      index_ = index;
      sub_ = sub;
      if (value.size() <= 4 && !value.empty()) {
        hal::CanFrame frame = Response(static_cast<std::uint8_t>(0x43 | (4 - value.size()) << 2));
        std::copy(value.begin(), value.end(), frame.data.begin() + 4);
        state_ = State::kIdle;
        return frame;
      }
      buffer_ = std::move(value);
      offset_ = 0;
      toggle_ = false;
      state_ = State::kUploading;
      hal::CanFrame frame = Response(0x41);
      WriteU32(&frame.data[4], static_cast<std::uint32_t>(buffer_.size()));
      return frame;
    }
    case 3: {  // upload segment
      if (state_ != State::kUploading) return Abort(index_, sub_, abort_code::kUnknownCommand);
      if (static_cast<bool>(byte0 & 0x10) != toggle_) return Abort(index_, sub_, abort_code::kToggleBit);
      const std::size_t chunk = std::min<std::size_t>(7, buffer_.size() - offset_);
      const bool last = offset_ + chunk == buffer_.size();
      hal::CanFrame frame;
      frame.id = drivers::cob::kSdoTx + node_id_;
      frame.dlc = 8;
      frame.data[0] = static_cast<std::uint8_t>(toggle_ << 4 | (7 - chunk) << 1 | (last ? 1 : 0));
      std::copy_n(buffer_.begin() + static_cast<std::ptrdiff_t>(offset_), chunk, frame.data.begin() + 1);
      offset_ += chunk;
      toggle_ = !toggle_;
      if (last) state_ = State::kIdle;
      return frame;
    }
    case 1: {  // initiate download
      index_ = index;
      sub_ = sub;
      const bool expedited = byte0 & 0x02;
      const bool size_indicated = byte0 & 0x01;
      if (expedited) {
        std::size_t size = 4;
        if (size_indicated) {
          size = 4 - ((byte0 >> 2) & 0x03);
        } else if (const ObjectEntry* entry = dictionary_.Find(index, sub);
                   entry != nullptr && !entry->is_string) {
          size = std::min<std::size_t>(4, entry->value.size());  // no size given: the object's own size
        }
        const std::span<const std::uint8_t> value(request.data.data() + 4, size);
        if (const std::uint32_t code = dictionary_.Write(index, sub, value); code != 0)
          return Abort(index, sub, code);
        state_ = State::kIdle;
        return Response(0x60);
      }
      if (!size_indicated) return Abort(index, sub, abort_code::kUnknownCommand);
      if (dictionary_.Find(index, sub) == nullptr) {
        return Abort(index, sub,
                     dictionary_.HasIndex(index) ? abort_code::kNoSubindex : abort_code::kNoObject);
      }
      expected_size_ = ReadU32(&request.data[4]);
      if (expected_size_ > 4096) return Abort(index, sub, abort_code::kOutOfMemory);
      buffer_.clear();
      toggle_ = false;
      state_ = State::kDownloading;
      return Response(0x60);
    }
    case 0: {  // download segment
      if (state_ != State::kDownloading) return Abort(index_, sub_, abort_code::kUnknownCommand);
      if (static_cast<bool>(byte0 & 0x10) != toggle_) return Abort(index_, sub_, abort_code::kToggleBit);
      const std::size_t unused = (byte0 >> 1) & 0x07;
      buffer_.insert(buffer_.end(), request.data.begin() + 1,
                     request.data.begin() + 8 - static_cast<std::ptrdiff_t>(unused));
      if (buffer_.size() > expected_size_) return Abort(index_, sub_, abort_code::kLengthTooHigh);
      hal::CanFrame frame;
      frame.id = drivers::cob::kSdoTx + node_id_;
      frame.dlc = 8;
      frame.data[0] = static_cast<std::uint8_t>(0x20 | toggle_ << 4);
      toggle_ = !toggle_;
      if (byte0 & 0x01) {
        if (buffer_.size() != expected_size_) return Abort(index_, sub_, abort_code::kLengthMismatch);
        if (const std::uint32_t code = dictionary_.Write(index_, sub_, buffer_); code != 0) {
          return Abort(index_, sub_, code);
        }
        state_ = State::kIdle;
      }
      return frame;
    }
    case 4:  // abort from the client
      state_ = State::kIdle;
      return std::nullopt;
    default:
      return Abort(index, sub, abort_code::kUnknownCommand);
  }
}

}  // namespace ioct::tools
