// ReceiverMicroscopeSource (host/service/receiver_microscope_source.h) on the real microscope receiver,
// fed over a loopback socket by a test microscope: volumes acquired before the owner's not-before time are
// dropped, a later one is handed out, and silence ends in the receiver's timeout with the reason.

#include "ioct/host/service/receiver_microscope_source.h"

#include <doctest/doctest.h>

#include <chrono>
#include <thread>

#include "ioct/proto/connection.h"
#include "ioct/proto/frame_codec.h"
#include "ioct/proto/protocol_version.h"

namespace ioct::host::service {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

std::int64_t Ns(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

// Sends the two B-scans of a 4 x 2 x 4 volume acquired at `acquired` (the host's steady clock, as the
// simulator's microscope stamps them on one machine), every sample `value`.
void SendVolume(proto::Connection& link, std::uint64_t volume_id, Clock::time_point acquired, char value) {
  for (std::uint32_t j = 0; j < 2; ++j) {
    ioct::v1::MicroscopeToHost message;
    ioct::v1::BScan& bscan = *message.mutable_bscan();
    bscan.set_volume_id(volume_id);
    bscan.set_bscan_index(j);
    bscan.set_bscan_count(2);
    bscan.set_ascan_count(4);
    bscan.set_samples_per_ascan(4);
    bscan.set_sample_type(ioct::v1::SAMPLE_TYPE_UINT8);
    bscan.set_spacing_x_um(10.0);
    bscan.set_spacing_y_um(20.0);
    bscan.set_spacing_z_um(3.0);
    bscan.set_acquisition_time_ns(Ns(acquired) + j * 1'000'000);
    bscan.set_payload(std::string(16, value));
    REQUIRE(link.Send(message).ok());
  }
}

TEST_CASE("ReceiverMicroscopeSource hands out the first volume acquired after its not-before time") {
  MicroscopeReceiverOptions options;
  options.endpoint = "tcp:127.0.0.1:0";
  options.assembler.volume_timeout = 500ms;
  auto listening = MicroscopeReceiver::Listen(options);
  REQUIRE(listening.ok());
  Clock::time_point motion_end = Clock::now();
  ReceiverMicroscopeSource source(std::move(listening.value()), 2000ms, [&] { return motion_end; });
  auto connected = proto::Connection::Connect(proto::Endpoint::Parse(source.receiver().endpoint()).value(),
                                              proto::kMaxBScanMessageBytes, 2000ms);
  REQUIRE(connected.ok());
  proto::Connection& microscope = connected.value();
  ioct::v1::MicroscopeToHost hello;
  hello.mutable_hello()->set_protocol_version(proto::kProtocolVersion);
  hello.mutable_hello()->set_role(ioct::v1::ROLE_MICROSCOPE);
  hello.mutable_hello()->set_name("test-microscope");
  REQUIRE(microscope.Send(hello).ok());

  // Volume 1 was imaged while the robot still moved (before motion_end), volume 2 after.
  SendVolume(microscope, 1, motion_end - 50ms, '\x10');
  SendVolume(microscope, 2, motion_end + 5ms, '\x40');
  ioct::host::Volume volume;
  std::string why;
  REQUIRE_MESSAGE(source.Acquire(&volume, nullptr, &why), why);
  CHECK(source.last_info().volume_id == 2);
  CHECK(source.last_info().complete);
  CHECK(volume.geometry().ascan_count == 4);
  CHECK(volume.geometry().bscan_count == 2);
  CHECK(volume.geometry().spacing_y_um == doctest::Approx(20.0));

  // Nothing newer arrives: the receiver's timeout, with its reason.
  motion_end = Clock::now();
  const auto start = Clock::now();
  CHECK_FALSE(source.Acquire(&volume, nullptr, &why));
  CHECK(Clock::now() - start >= 1900ms);
  CHECK_MESSAGE(why.rfind("microscope: ", 0) == 0, why);
  CHECK_MESSAGE(why.find("timeout") != std::string::npos, why);
}

TEST_CASE("ReceiverMicroscopeSource refuses a missing receiver and a zero timeout") {
  CHECK_THROWS_AS(ReceiverMicroscopeSource(nullptr, 100ms, {}), std::invalid_argument);
  MicroscopeReceiverOptions options;
  options.endpoint = "tcp:127.0.0.1:0";
  auto listening = MicroscopeReceiver::Listen(options);
  REQUIRE(listening.ok());
  CHECK_THROWS_AS(ReceiverMicroscopeSource(std::move(listening.value()), 0ms, {}), std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host::service
