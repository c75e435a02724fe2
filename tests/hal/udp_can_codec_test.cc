#include "ioct/hal/udp_can_codec.h"

#include <doctest/doctest.h>

#include <array>
#include <map>
#include <msgpack.hpp>
#include <random>
#include <string>
#include <vector>

using namespace ioct::hal;

namespace {

CanFrame Frame(std::uint32_t id, std::vector<std::uint8_t> bytes) {
  CanFrame frame;
  frame.id = id;
  frame.dlc = static_cast<std::uint8_t>(bytes.size());
  for (std::size_t i = 0; i < bytes.size(); ++i) frame.data[i] = bytes[i];
  return frame;
}

std::span<const std::uint8_t> Bytes(const msgpack::sbuffer& buffer) {
  return {reinterpret_cast<const std::uint8_t*>(buffer.data()), buffer.size()};
}

// A message map packed by msgpack-cxx the way msgpack-python packs python-can's dict.
msgpack::sbuffer PythonStyle(std::uint32_t id, bool extended, const std::vector<std::uint8_t>& data,
                             bool fd = false, int dlc = -1) {
  msgpack::sbuffer buffer;
  msgpack::packer<msgpack::sbuffer> pk(buffer);
  pk.pack_map(11);
  pk.pack(std::string("timestamp"));
  pk.pack(1797280956.337192);
  pk.pack(std::string("arbitration_id"));
  pk.pack(id);
  pk.pack(std::string("is_extended_id"));
  pk.pack(extended);
  pk.pack(std::string("is_remote_frame"));
  pk.pack(false);
  pk.pack(std::string("is_error_frame"));
  pk.pack(false);
  pk.pack(std::string("channel"));
  pk.pack_nil();
  pk.pack(std::string("dlc"));
  pk.pack(dlc < 0 ? static_cast<int>(data.size()) : dlc);
  pk.pack(std::string("data"));
  pk.pack_bin(static_cast<std::uint32_t>(data.size()));
  pk.pack_bin_body(reinterpret_cast<const char*>(data.data()), static_cast<std::uint32_t>(data.size()));
  pk.pack(std::string("is_fd"));
  pk.pack(fd);
  pk.pack(std::string("bitrate_switch"));
  pk.pack(false);
  pk.pack(std::string("error_state_indicator"));
  pk.pack(false);
  return buffer;
}

}  // namespace

TEST_CASE("DecodeUdpCanFrame reads a python-can message map packed by an independent msgpack library") {
  const msgpack::sbuffer buffer = PythonStyle(0x1ABCDE0, true, {0xDE, 0xAD, 0xBE, 0xEF});
  CanFrame frame;
  REQUIRE(DecodeUdpCanFrame(Bytes(buffer), frame).ok());
  CHECK(frame.id == 0x1ABCDE0);
  CHECK(frame.extended);
  CHECK(frame.dlc == 4);
  CHECK(frame.data[3] == 0xEF);
}

TEST_CASE("EncodeUdpCanFrame writes the eleven python-can keys in order with python's value types") {
  std::array<char, kMaxUdpCanDatagramBytes> out{};
  const CanFrame frame = Frame(0x181, {1, 2, 3, 4, 5, 6});
  const std::size_t size = EncodeUdpCanFrame(frame, 12.5, out);
  REQUIRE(size > 0);
  const msgpack::object_handle handle = msgpack::unpack(out.data(), size);
  const msgpack::object& map = handle.get();
  REQUIRE(map.type == msgpack::type::MAP);
  REQUIRE(map.via.map.size == 11);
  const std::vector<std::string> keys = {
      "timestamp", "arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame",       "channel",
      "dlc",       "data",           "is_fd",          "bitrate_switch",  "error_state_indicator"};
  for (std::uint32_t i = 0; i < 11; ++i) {
    CHECK(map.via.map.ptr[i].key.as<std::string>() == keys[i]);
  }
  CHECK(map.via.map.ptr[0].val.type == msgpack::type::FLOAT64);
  CHECK(map.via.map.ptr[0].val.as<double>() == 12.5);
  CHECK(map.via.map.ptr[1].val.as<std::uint32_t>() == 0x181);
  CHECK(map.via.map.ptr[2].val.type == msgpack::type::BOOLEAN);
  CHECK(map.via.map.ptr[5].val.type == msgpack::type::NIL);
  CHECK(map.via.map.ptr[7].val.type == msgpack::type::BIN);
  CHECK(map.via.map.ptr[7].val.via.bin.size == 6);
}

TEST_CASE("Encoding then decoding returns every random frame unchanged") {
  std::mt19937 random(42);
  std::array<char, kMaxUdpCanDatagramBytes> out{};
  for (int trial = 0; trial < 2000; ++trial) {
    CanFrame frame;
    frame.extended = random() % 2;
    frame.id = frame.extended ? random() % (CanFrame::kMaxExtendedId + 1) : random() % 0x800;
    frame.remote = random() % 8 == 0;
    frame.dlc = static_cast<std::uint8_t>(random() % 9);
    for (int i = 0; i < frame.dlc; ++i) frame.data[i] = static_cast<std::uint8_t>(random());
    const std::size_t size = EncodeUdpCanFrame(frame, trial * 0.001, out);
    REQUIRE(size > 0);
    CanFrame decoded;
    REQUIRE(DecodeUdpCanFrame({reinterpret_cast<const std::uint8_t*>(out.data()), size}, decoded).ok());
    CHECK(SameContent(frame, decoded));
  }
}

TEST_CASE("DecodeUdpCanFrame rejects CAN FD, oversize payloads and inconsistent dlc") {
  CanFrame frame;
  CHECK(DecodeUdpCanFrame(Bytes(PythonStyle(1, false, {1}, true)), frame).code() == HalCode::kUnsupported);
  CHECK(DecodeUdpCanFrame(Bytes(PythonStyle(1, false, std::vector<std::uint8_t>(12, 0))), frame).code() ==
        HalCode::kMalformed);
  CHECK(DecodeUdpCanFrame(Bytes(PythonStyle(1, false, {1, 2}, false, 5)), frame).code() ==
        HalCode::kMalformed);
  CHECK(DecodeUdpCanFrame(Bytes(PythonStyle(0x800, false, {1})), frame).code() == HalCode::kMalformed);
}

TEST_CASE("DecodeUdpCanFrame never reads past a truncated or garbage datagram") {
  const msgpack::sbuffer buffer = PythonStyle(0x123, false, {1, 2, 3, 4, 5, 6, 7, 8});
  CanFrame frame;
  for (std::size_t length = 0; length < buffer.size(); ++length) {
    CAPTURE(length);
    CHECK_FALSE(DecodeUdpCanFrame(Bytes(buffer).first(length), frame).ok());
  }
  std::mt19937 random(7);
  std::vector<std::uint8_t> junk(64);
  for (int trial = 0; trial < 5000; ++trial) {
    for (auto& byte : junk) byte = static_cast<std::uint8_t>(random());
    junk[0] = static_cast<std::uint8_t>(0x80 | (random() % 16));  // looks like a map
    (void)DecodeUdpCanFrame(std::span<const std::uint8_t>(junk.data(), random() % junk.size()), frame);
  }
}

TEST_CASE("EncodeUdpCanFrame returns 0 when the buffer is too small") {
  std::array<char, 16> small{};
  CHECK(EncodeUdpCanFrame(Frame(1, {1}), 0.0, small) == 0);
}

TEST_CASE("Error frames keep error-class ids above 11 bits through a round trip") {
  CanFrame error;
  error.error = true;
  error.id = can_error::kBusOff | 0x800;  // classes beyond 11 bits are legal in an error frame's id
  error.dlc = 8;
  REQUIRE(error.Valid());
  std::array<char, kMaxUdpCanDatagramBytes> out{};
  const std::size_t size = EncodeUdpCanFrame(error, 0.0, out);
  CanFrame decoded;
  REQUIRE(DecodeUdpCanFrame({reinterpret_cast<const std::uint8_t*>(out.data()), size}, decoded).ok());
  CHECK(decoded.Valid());
  CHECK(decoded.error);
  CHECK(decoded.id == error.id);
}
