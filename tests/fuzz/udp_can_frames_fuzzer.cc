// libFuzzer target for the python-can udp_multicast datagram decoder (bytes from the network).
// Checks: no crash / sanitizer report, and a decoded frame re-encodes and decodes to itself.
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "ioct/hal/udp_can_codec.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ioct::hal::CanFrame frame;
  if (!ioct::hal::DecodeUdpCanFrame({data, size}, frame).ok()) return 0;
  if (!frame.Valid()) std::abort();
  std::array<char, ioct::hal::kMaxUdpCanDatagramBytes> out{};
  const std::size_t length = ioct::hal::EncodeUdpCanFrame(frame, 0.0, out);
  ioct::hal::CanFrame again;
  if (length == 0 ||
      !ioct::hal::DecodeUdpCanFrame({reinterpret_cast<const std::uint8_t*>(out.data()), length}, again)
           .ok() ||
      !ioct::hal::SameContent(frame, again)) {
    std::abort();
  }
  return 0;
}
