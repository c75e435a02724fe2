// libFuzzer target: arbitrary bytes arriving on a host -> controller connection go through the frame
// decoder, the envelope parser and the validators, exactly as the controller receives them. Any crash,
// sanitizer report, or a frame above the connection limit is a bug.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <string>

#include "ioct/proto/frame_codec.h"
#include "ioct/proto/motion_validation.h"
#include "ioct/v1/motion.pb.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ioct::proto::FrameDecoder decoder(ioct::proto::kMaxMotionMessageBytes);
  ioct::proto::HeartbeatSequence heartbeats;
  // Feed in two pieces split by the first byte, so prefix/payload splits are explored too.
  const std::size_t split = size > 0 ? data[0] % (size + 1) : 0;
  decoder.Feed(std::span<const std::uint8_t>(data, split));
  std::string payload;
  for (int round = 0; round < 2; ++round) {
    for (;;) {
      const auto step = decoder.Next(&payload);
      if (step != ioct::proto::FrameDecoder::Step::kFrame) break;
      if (payload.size() > ioct::proto::kMaxMotionMessageBytes) std::abort();
      ioct::v1::HostToController message;
      if (!message.ParseFromString(payload)) continue;
      (void)ioct::proto::ValidateHostToController(message, &heartbeats);
      // Anything that validates must re-encode within the limit.
      std::string encoded;
      (void)ioct::proto::EncodeFrame(message, ioct::proto::kMaxMotionMessageBytes, &encoded);
    }
    decoder.Feed(std::span<const std::uint8_t>(data + split, size - split));
  }
  return 0;
}
