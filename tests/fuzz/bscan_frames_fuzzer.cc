// libFuzzer target: arbitrary bytes on a microscope -> host connection through the frame decoder and
// the MicroscopeToHost parser, with a small maximum so oversize prefixes are exercised.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <string>

#include "ioct/proto/frame_codec.h"
#include "ioct/proto/motion_validation.h"
#include "ioct/v1/bscan.pb.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  constexpr std::size_t kLimit = 4096;
  ioct::proto::FrameDecoder decoder(kLimit);
  decoder.Feed(std::span<const std::uint8_t>(data, size));
  std::string payload;
  while (decoder.Next(&payload) == ioct::proto::FrameDecoder::Step::kFrame) {
    if (payload.size() > kLimit) std::abort();
    ioct::v1::MicroscopeToHost message;
    if (message.ParseFromString(payload) && message.has_hello()) {
      (void)ioct::proto::ValidateHello(message.hello(), ioct::v1::ROLE_MICROSCOPE);
    }
  }
  return 0;
}
