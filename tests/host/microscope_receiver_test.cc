#include "ioct/host/microscope_receiver.h"

#include <doctest/doctest.h>

#include <chrono>
#include <memory>
#include <string>
#include <thread>

#include "allocation_guard.h"
#include "ioct/proto/connection.h"
#include "ioct/proto/protocol_version.h"

namespace ioct::host {
namespace {

using std::chrono::milliseconds;

proto::Connection ConnectAsMicroscope(const MicroscopeReceiver& receiver, const std::string& name = "test-scanner") {
  auto connected = proto::Connection::Connect(proto::Endpoint::Parse(receiver.endpoint()).value(),
                                              proto::kMaxBScanMessageBytes, milliseconds(2000));
  REQUIRE(connected.ok());
  ioct::v1::MicroscopeToHost hello;
  hello.mutable_hello()->set_protocol_version(proto::kProtocolVersion);
  hello.mutable_hello()->set_role(ioct::v1::ROLE_MICROSCOPE);
  hello.mutable_hello()->set_name(name);
  REQUIRE(connected.value().Send(hello).ok());
  return std::move(connected.value());
}

template <typename Predicate>
bool WaitFor(Predicate done) {
  for (int n = 0; n < 200 && !done(); ++n) std::this_thread::sleep_for(milliseconds(10));
  return done();
}

TEST_CASE("MicroscopeReceiver survives running out of memory for a volume: connection dropped, reason kept") {
  MicroscopeReceiverOptions options;
  options.endpoint = "tcp:127.0.0.1:0";
  auto listening = MicroscopeReceiver::Listen(options);
  REQUIRE(listening.ok());
  MicroscopeReceiver& receiver = *listening.value();
  proto::Connection first = ConnectAsMicroscope(receiver);
  REQUIRE(WaitFor([&] { return receiver.connections() == 1; }));

  // A valid B-scan of a 256 MiB volume (1024 x 1024 uint8 per B-scan, 256 B-scans), while allocations
  // above 64 MiB are refused: the assembler's std::bad_alloc once escaped the receive thread and
  // terminated the process.
  ioct::v1::MicroscopeToHost message;
  ioct::v1::BScan& bscan = *message.mutable_bscan();
  bscan.set_volume_id(1);
  bscan.set_bscan_index(0);
  bscan.set_bscan_count(256);
  bscan.set_ascan_count(1024);
  bscan.set_samples_per_ascan(1024);
  bscan.set_sample_type(ioct::v1::SAMPLE_TYPE_UINT8);
  bscan.set_spacing_x_um(2.5);
  bscan.set_spacing_y_um(25.0);
  bscan.set_spacing_z_um(3.3);
  bscan.set_payload(std::string(std::size_t{1} << 20, '\x10'));
  {
    const testing::AllocationCap cap(std::size_t{64} << 20);
    REQUIRE(first.Send(message).ok());
    CHECK(WaitFor([&] { return receiver.last_problem().find("out of memory") != std::string::npos; }));
    CHECK(cap.refused() >= 1);
  }
  CHECK_MESSAGE(receiver.last_problem().find("connection closed") != std::string::npos,
                receiver.last_problem());

  // The receiver still serves: a new microscope is accepted.
  proto::Connection second = ConnectAsMicroscope(receiver);
  CHECK(WaitFor([&] { return receiver.connections() == 2; }));
}

// One B-scan of a small 2-B-scan volume (4 A-scans of 4 samples).
ioct::v1::MicroscopeToHost SmallBScan(std::uint64_t volume_id, std::uint32_t index) {
  ioct::v1::MicroscopeToHost message;
  ioct::v1::BScan& bscan = *message.mutable_bscan();
  bscan.set_volume_id(volume_id);
  bscan.set_bscan_index(index);
  bscan.set_bscan_count(2);
  bscan.set_ascan_count(4);
  bscan.set_samples_per_ascan(4);
  bscan.set_sample_type(ioct::v1::SAMPLE_TYPE_UINT8);
  bscan.set_spacing_x_um(10.0);
  bscan.set_spacing_y_um(10.0);
  bscan.set_spacing_z_um(3.0);
  bscan.set_payload(std::string(16, '\x20'));
  return message;
}

// A receiver on a free loopback port.
std::unique_ptr<MicroscopeReceiver> ListenWithTakeoverSilence(milliseconds silence) {
  MicroscopeReceiverOptions options;
  options.endpoint = "tcp:127.0.0.1:0";
  options.takeover_silence = silence;
  auto listening = MicroscopeReceiver::Listen(options);
  REQUIRE(listening.ok());
  return std::move(listening.value());
}

TEST_CASE("A second microscope cannot cut into a live stream and takes over once the first falls silent") {
  const auto listening = ListenWithTakeoverSilence(milliseconds(300));
  MicroscopeReceiver& receiver = *listening;
  proto::Connection first = ConnectAsMicroscope(receiver, "first");
  REQUIRE(WaitFor([&] { return receiver.connections() == 1; }));
  proto::Connection second = ConnectAsMicroscope(receiver, "second");  // waits in the backlog
  // The first streams for a second, a B-scan every 20 ms: the second is never accepted meanwhile.
  std::uint64_t volume = 1;
  for (int n = 0; n < 50; ++n) {
    REQUIRE(first.Send(SmallBScan(volume, static_cast<std::uint32_t>(n % 2))).ok());
    if (n % 2 == 1) ++volume;
    std::this_thread::sleep_for(milliseconds(20));
    CHECK(receiver.connections() == 1);
  }
  CHECK(receiver.volumes_assembled() >= 10);
  // Silent (hung, connection still open): after 300 ms the second replaces it.
  const auto silent_since = std::chrono::steady_clock::now();
  REQUIRE(WaitFor([&] { return receiver.connections() == 2; }));
  CHECK(std::chrono::steady_clock::now() - silent_since >= milliseconds(250));
  CHECK_MESSAGE(receiver.last_problem().find("replaced by 'second'") != std::string::npos, receiver.last_problem());
}

TEST_CASE("A microscope that closes its connection is replaced at once by the next") {
  const auto listening = ListenWithTakeoverSilence(milliseconds(5000));
  MicroscopeReceiver& receiver = *listening;
  {
    proto::Connection first = ConnectAsMicroscope(receiver, "first");
    REQUIRE(WaitFor([&] { return receiver.connections() == 1; }));
    REQUIRE(first.Send(SmallBScan(1, 0)).ok());
  }  // closed: the restarted scanner
  const auto closed_at = std::chrono::steady_clock::now();
  proto::Connection restarted = ConnectAsMicroscope(receiver, "restarted");
  REQUIRE(WaitFor([&] { return receiver.connections() == 2; }));
  CHECK(std::chrono::steady_clock::now() - closed_at < milliseconds(1000));
}

}  // namespace
}  // namespace ioct::host
