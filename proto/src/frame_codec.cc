#include "ioct/proto/frame_codec.h"

#include <google/protobuf/message_lite.h>

#include <algorithm>
#include <string>

namespace ioct::proto {
namespace {

// A varint32 occupies at most 5 bytes (CodedOutputStream::VarintSize32).
constexpr std::size_t kMaxVarint32Bytes = 5;

void AppendVarint32(std::uint32_t value, std::string* out) {
  while (value >= 0x80) {
    out->push_back(static_cast<char>((value & 0x7F) | 0x80));
    value >>= 7;
  }
  out->push_back(static_cast<char>(value));
}

}  // namespace

LinkStatus EncodeFrame(const google::protobuf::MessageLite& message, std::size_t max_message_bytes,
                       std::string* out) {
  const std::size_t size = message.ByteSizeLong();
  if (size > max_message_bytes) {
    return {LinkCode::kOversize, "message of " + std::to_string(size) + " bytes exceeds the " +
                                     std::to_string(max_message_bytes) + "-byte limit of this connection"};
  }
  AppendVarint32(static_cast<std::uint32_t>(size), out);
  const std::size_t start = out->size();
  out->resize(start + size);
  if (!message.SerializeToArray(out->data() + start, static_cast<int>(size))) {
    out->resize(start);
    return {LinkCode::kParse, "message could not be serialised (missing required fields?)"};
  }
  return LinkStatus::Ok();
}

FrameDecoder::FrameDecoder(std::size_t max_message_bytes) : max_message_bytes_(max_message_bytes) {}

void FrameDecoder::Feed(std::span<const std::uint8_t> bytes) {
  if (!status_.ok() || bytes.empty()) return;
  // Compact once the consumed prefix dominates, so the buffer does not grow without bound.
  if (read_offset_ > 0 && read_offset_ >= buffer_.size() / 2) {
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(read_offset_));
    read_offset_ = 0;
  }
  buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
}

FrameDecoder::Step FrameDecoder::Peek(std::size_t* payload_bytes, std::size_t* prefix_bytes,
                                      LinkStatus* error) const {
  const std::size_t available = buffer_.size() - read_offset_;
  const std::uint8_t* data = buffer_.data() + read_offset_;
  std::uint64_t size = 0;
  for (std::size_t n = 0; n < std::min(available, kMaxVarint32Bytes); ++n) {
    size |= static_cast<std::uint64_t>(data[n] & 0x7F) << (7 * n);
    if ((data[n] & 0x80) != 0) continue;
    if (size > 0xFFFFFFFFull) {
      *error = {LinkCode::kBadPrefix, "size prefix " + std::to_string(size) + " exceeds 2^32 - 1"};
      return Step::kError;
    }
    if (size > max_message_bytes_) {
      *error = {LinkCode::kOversize, "frame of " + std::to_string(size) + " bytes exceeds the " +
                                         std::to_string(max_message_bytes_) + "-byte limit of this connection"};
      return Step::kError;
    }
    *payload_bytes = static_cast<std::size_t>(size);
    *prefix_bytes = n + 1;
    return available - (n + 1) < size ? Step::kNeedMore : Step::kFrame;
  }
  if (available >= kMaxVarint32Bytes) {
    *error = {LinkCode::kBadPrefix, "size prefix longer than 5 bytes: not a varint32"};
    return Step::kError;
  }
  return Step::kNeedMore;
}

bool FrameDecoder::HasFrame() const {
  std::size_t payload_bytes = 0;
  std::size_t prefix_bytes = 0;
  LinkStatus error;
  return status_.ok() && Peek(&payload_bytes, &prefix_bytes, &error) == Step::kFrame;
}

FrameDecoder::Step FrameDecoder::Next(std::string* payload) {
  if (!status_.ok()) return Step::kError;
  std::size_t payload_bytes = 0;
  std::size_t prefix_bytes = 0;
  const Step step = Peek(&payload_bytes, &prefix_bytes, &status_);
  if (step != Step::kFrame) return step;
  const std::uint8_t* data = buffer_.data() + read_offset_ + prefix_bytes;
  payload->assign(reinterpret_cast<const char*>(data), payload_bytes);
  read_offset_ += prefix_bytes + payload_bytes;
  if (read_offset_ == buffer_.size()) {
    buffer_.clear();
    read_offset_ = 0;
  }
  return Step::kFrame;
}

}  // namespace ioct::proto
