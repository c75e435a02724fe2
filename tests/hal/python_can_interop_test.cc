// Our simulated CAN bus against python-can 4.1's own udp_multicast interface (an independent
// implementation of the wire format), in a separate process.
#include <doctest/doctest.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <string>

#include "ioct/hal/udp_can_codec.h"
#include "ioct/hal/udp_multicast_can_bus.h"
#include "test_ports.h"

using namespace ioct::hal;
using namespace std::chrono_literals;

namespace {

std::string Run(const std::string& command) {
  std::string output;
  FILE* pipe = ::popen(command.c_str(), "r");
  REQUIRE(pipe != nullptr);
  std::array<char, 512> buffer{};
  while (std::fgets(buffer.data(), buffer.size(), pipe) != nullptr) output += buffer.data();
  ::pclose(pipe);
  return output;
}

std::string Hex(const char* data, std::size_t size) {
  std::string text;
  char byte[3];
  for (std::size_t i = 0; i < size; ++i) {
    std::snprintf(byte, sizeof(byte), "%02x", static_cast<unsigned char>(data[i]));
    text += byte;
  }
  return text;
}

}  // namespace

TEST_CASE("Our encoding is byte-identical to python-can's pack_message") {
  const std::string script =
      "from can import Message; from can.interfaces.udp_multicast.utils import pack_message; "
      "print(pack_message(Message(timestamp=1234.5, arbitration_id=0x181, is_extended_id=False, "
      "data=bytes([0x37, 0x06, 0x10, 0x27, 0, 0]))).hex())";
  const std::string python = Run(std::string(IOCT_PYTHON) + " -c \"" + script + "\" 2>&1");
  CanFrame frame;
  frame.id = 0x181;
  frame.dlc = 6;
  frame.data = {0x37, 0x06, 0x10, 0x27, 0, 0};
  std::array<char, kMaxUdpCanDatagramBytes> out{};
  const std::size_t size = EncodeUdpCanFrame(frame, 1234.5, out);
  CHECK(Hex(out.data(), size) + "\n" == python);
}

TEST_CASE("A python-can peer receives our frames and we receive its answers") {
  for (const char* group : {"239.74.163.2", "ff15:7079:7468:6f6e:6465:6d6f:6d63:6173"}) {
    CAPTURE(group);
    const std::uint16_t port = ioct::testing::UniquePort();
    UdpMulticastCanBus bus(group, port, {});
    const std::string command = std::string(IOCT_PYTHON) +
                                " " IOCT_SOURCE_DIR "/tests/hal/python_can_peer.py " + group + " " +
                                std::to_string(port);
    FILE* peer = ::popen(command.c_str(), "r");
    REQUIRE(peer != nullptr);
    std::array<char, 128> line{};
    REQUIRE(std::fgets(line.data(), line.size(), peer) != nullptr);
    REQUIRE(std::string(line.data()) == "ready\n");
    int answers = 0;
    for (int k = 0; k < 5; ++k) {
      CanFrame frame;
      frame.id = 0x100 + static_cast<std::uint32_t>(k);
      frame.extended = k == 4;
      frame.dlc = static_cast<std::uint8_t>(k + 1);
      for (int i = 0; i < frame.dlc; ++i) frame.data[i] = static_cast<std::uint8_t>(10 * k + i);
      REQUIRE(bus.Send(frame).ok());
      const auto deadline = std::chrono::steady_clock::now() + 3s;
      CanFrame answer;
      while (std::chrono::steady_clock::now() < deadline) {
        if (bus.Receive(answer, 100ms).ok() && answer.id == frame.id + 0x400) break;
      }
      REQUIRE(answer.id == frame.id + 0x400);
      CHECK(answer.extended == frame.extended);
      CHECK(answer.dlc == frame.dlc);
      CHECK(answer.data[0] == frame.data[frame.dlc - 1]);
      ++answers;
    }
    CanFrame stop;
    stop.id = 0x7E0;
    REQUIRE(bus.Send(stop).ok());
    std::string transcript;
    while (std::fgets(line.data(), line.size(), peer) != nullptr) transcript += line.data();
    const int status = ::pclose(peer);
    CHECK(status == 0);
    CHECK(answers == 5);
    CHECK(transcript.find("answered 0x104 dlc 5") != std::string::npos);
  }
}
