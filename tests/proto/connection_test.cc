#include "ioct/proto/connection.h"

#include <doctest/doctest.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <string>
#include <thread>

#include "ioct/proto/motion_validation.h"
#include "ioct/proto/protocol_version.h"
#include "ioct/v1/bscan.pb.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::proto {
namespace {

using std::chrono::milliseconds;

Endpoint MustParse(const std::string& text) {
  auto endpoint = Endpoint::Parse(text);
  REQUIRE_MESSAGE(endpoint.ok(), endpoint.status().ToString());
  return endpoint.value();
}

Listener MustListen(const std::string& text, std::size_t max_bytes = kMaxMotionMessageBytes) {
  auto listener = Listener::Listen(MustParse(text), max_bytes);
  REQUIRE_MESSAGE(listener.ok(), listener.status().ToString());
  return std::move(listener.value());
}

Connection MustConnect(const Endpoint& endpoint, std::size_t max_bytes = kMaxMotionMessageBytes) {
  auto connection = Connection::Connect(endpoint, max_bytes, milliseconds(2000));
  REQUIRE_MESSAGE(connection.ok(), connection.status().ToString());
  return std::move(connection.value());
}

ioct::v1::HostToController Hello() {
  ioct::v1::HostToController message;
  message.mutable_hello()->set_protocol_version(kProtocolVersion);
  message.mutable_hello()->set_role(ioct::v1::ROLE_HOST);
  return message;
}

}  // namespace

TEST_CASE("Endpoint parses tcp and unix forms and rejects others with the accepted forms") {
  CHECK(MustParse("tcp:127.0.0.1:7301").port == 7301);
  CHECK(MustParse("tcp:[::1]:80").host == "::1");
  CHECK(MustParse("unix:/tmp/x.sock").path == "/tmp/x.sock");
  for (const char* bad : {"", "tcp:", "tcp:127.0.0.1", "tcp:127.0.0.1:99999", "tcp::80", "udp:1.2.3.4:5",
                          "unix:", "tcp:host:12ab"}) {
    auto parsed = Endpoint::Parse(bad);
    CHECK_MESSAGE(!parsed.ok(), bad);
    CHECK(parsed.status().code() == LinkCode::kAddress);
  }
  CHECK(Endpoint::Parse("bogus").status().message().find("tcp:HOST:PORT") != std::string::npos);
}

TEST_CASE("Connection carries messages both ways over TCP loopback") {
  Listener listener = MustListen("tcp:127.0.0.1:0");
  CHECK(listener.endpoint().port != 0);
  std::thread server([&] {
    auto accepted = listener.Accept(milliseconds(2000));
    REQUIRE(accepted.ok());
    ioct::v1::HostToController in;
    REQUIRE(accepted.value().Receive(&in, milliseconds(2000)).ok());
    ioct::v1::ControllerToHost out;
    out.mutable_hello()->set_protocol_version(in.hello().protocol_version());
    out.mutable_hello()->set_role(ioct::v1::ROLE_CONTROLLER);
    REQUIRE(accepted.value().Send(out).ok());
  });
  Connection client = MustConnect(listener.endpoint());
  REQUIRE(client.Send(Hello()).ok());
  ioct::v1::ControllerToHost reply;
  REQUIRE(client.Receive(&reply, milliseconds(2000)).ok());
  server.join();
  CHECK(reply.hello().role() == ioct::v1::ROLE_CONTROLLER);
  CHECK(reply.hello().protocol_version() == kProtocolVersion);
}

TEST_CASE("Connection's send limit can differ from its receive limit (the operator link)") {
  Listener listener = MustListen("tcp:127.0.0.1:0", 1024);  // accepted connections receive 1 KiB at most
  Connection client = MustConnect(listener.endpoint(), 1u << 20);
  auto accepted = listener.Accept(milliseconds(2000));
  REQUIRE(accepted.ok());
  Connection& server = accepted.value();
  CHECK(server.max_send_bytes() == 1024);  // by default the receive limit
  ioct::v1::Abort big;
  big.set_reason(std::string(4000, 'x'));
  ioct::v1::HostToController message;
  *message.mutable_abort() = big;
  CHECK(server.Send(message).code() == LinkCode::kOversize);
  server.set_max_send_bytes(1u << 20);
  REQUIRE(server.Send(message).ok());
  ioct::v1::HostToController received;
  REQUIRE(client.Receive(&received, milliseconds(2000)).ok());
  CHECK(received.abort().reason().size() == 4000);
  // Its receive limit is unchanged: the same message the other way is refused on the size prefix.
  REQUIRE(client.Send(message).ok());
  CHECK(server.Receive(&received, milliseconds(2000)).code() == LinkCode::kOversize);
}

TEST_CASE("Connection carries a 4 MB B-scan over a Unix socket despite partial reads and writes") {
  const std::string path = "/tmp/ioct_connection_test_" + std::to_string(::getpid()) + ".sock";
  Listener listener = MustListen("unix:" + path, kMaxBScanMessageBytes);
  ioct::v1::MicroscopeToHost sent;
  sent.mutable_bscan()->set_bscan_index(7);
  std::string payload(4u << 20, '\0');
  for (std::size_t n = 0; n < payload.size(); ++n) payload[n] = static_cast<char>(n * 31);
  sent.mutable_bscan()->set_payload(payload);
  std::thread server([&] {
    auto accepted = listener.Accept(milliseconds(2000));
    REQUIRE(accepted.ok());
    REQUIRE(accepted.value().Send(sent, milliseconds(5000)).ok());
  });
  Connection client = MustConnect(listener.endpoint(), kMaxBScanMessageBytes);
  ioct::v1::MicroscopeToHost received;
  REQUIRE(client.Receive(&received, milliseconds(5000)).ok());
  server.join();
  CHECK(received.bscan().bscan_index() == 7);
  CHECK(received.bscan().payload() == payload);
}

TEST_CASE("Receive times out without losing a partially received frame") {
  Listener listener = MustListen("tcp:127.0.0.1:0");
  Connection client = MustConnect(listener.endpoint());
  auto accepted = listener.Accept(milliseconds(2000));
  REQUIRE(accepted.ok());
  std::string frame;
  REQUIRE(EncodeFrame(Hello(), kMaxMotionMessageBytes, &frame).ok());
  REQUIRE(::send(client.fd(), frame.data(), 2, 0) == 2);
  ioct::v1::HostToController in;
  CHECK(accepted.value().Receive(&in, milliseconds(50)).code() == LinkCode::kTimeout);
  REQUIRE(::send(client.fd(), frame.data() + 2, frame.size() - 2, 0) == static_cast<ssize_t>(frame.size() - 2));
  REQUIRE(accepted.value().Receive(&in, milliseconds(2000)).ok());
  CHECK(in.hello().role() == ioct::v1::ROLE_HOST);
}

TEST_CASE("A stream that ends inside a frame is reported as truncated, at a boundary as closed") {
  Listener listener = MustListen("tcp:127.0.0.1:0");
  std::string frame;
  REQUIRE(EncodeFrame(Hello(), kMaxMotionMessageBytes, &frame).ok());
  for (const bool cut_inside : {true, false}) {
    Connection client = MustConnect(listener.endpoint());
    auto accepted = listener.Accept(milliseconds(2000));
    REQUIRE(accepted.ok());
    const std::size_t bytes = cut_inside ? frame.size() - 1 : frame.size();
    REQUIRE(::send(client.fd(), frame.data(), bytes, 0) == static_cast<ssize_t>(bytes));
    client.Close();
    ioct::v1::HostToController in;
    if (cut_inside) {
      CHECK(accepted.value().Receive(&in, milliseconds(2000)).code() == LinkCode::kTruncated);
    } else {
      REQUIRE(accepted.value().Receive(&in, milliseconds(2000)).ok());
      CHECK(accepted.value().Receive(&in, milliseconds(2000)).code() == LinkCode::kClosed);
    }
  }
}

TEST_CASE("A server rejects a connection sending garbage and keeps serving the others") {
  Listener listener = MustListen("tcp:127.0.0.1:0");
  std::atomic<int> good_served{0};
  std::atomic<int> rejected{0};
  // A minimal server loop as the controller runs it: Hello first, validate, Reject + close on bad bytes.
  std::thread server([&] {
    for (int n = 0; n < 3; ++n) {
      auto accepted = listener.Accept(milliseconds(3000));
      REQUIRE(accepted.ok());
      Connection& c = accepted.value();
      ioct::v1::HostToController in;
      LinkStatus status = c.Receive(&in, milliseconds(2000));
      HeartbeatSequence heartbeats;
      if (status.ok()) status = ValidateHostToController(in, &heartbeats);
      ioct::v1::ControllerToHost out;
      if (!status.ok()) {
        out.mutable_reject()->set_code(ioct::v1::REJECT_CODE_BAD_FRAME);
        out.mutable_reject()->set_message(status.ToString());
        (void)c.Send(out);
        ++rejected;
        continue;  // connection closes when `accepted` goes out of scope
      }
      out.mutable_hello()->set_role(ioct::v1::ROLE_CONTROLLER);
      REQUIRE(c.Send(out).ok());
      ++good_served;
    }
  });
  {
    Connection bad = MustConnect(listener.endpoint());
    const std::string garbage("\x05garbage-bytes", 14);
    REQUIRE(::send(bad.fd(), garbage.data(), garbage.size(), 0) == static_cast<ssize_t>(garbage.size()));
    ioct::v1::ControllerToHost reply;
    REQUIRE(bad.Receive(&reply, milliseconds(2000)).ok());
    CHECK(reply.has_reject());
    CHECK(bad.Receive(&reply, milliseconds(2000)).code() == LinkCode::kClosed);
  }
  for (int n = 0; n < 2; ++n) {
    Connection good = MustConnect(listener.endpoint());
    REQUIRE(good.Send(Hello()).ok());
    ioct::v1::ControllerToHost reply;
    REQUIRE(good.Receive(&reply, milliseconds(2000)).ok());
    CHECK(reply.has_hello());
  }
  server.join();
  CHECK(rejected == 1);
  CHECK(good_served == 2);
}

TEST_CASE("Connect to a port nobody listens on fails with an io error naming the endpoint") {
  Listener listener = MustListen("tcp:127.0.0.1:0");
  const Endpoint endpoint = listener.endpoint();
  { Listener gone = std::move(listener); }
  auto connection = Connection::Connect(endpoint, kMaxMotionMessageBytes, milliseconds(500));
  REQUIRE_FALSE(connection.ok());
  CHECK(connection.status().message().find(endpoint.ToString()) != std::string::npos);
}

}  // namespace ioct::proto
