#include "ioct/host/service/operator_server.h"

#include <doctest/doctest.h>
#include <sys/socket.h>

#include <chrono>
#include <thread>

#include "ioct/host/service/operator_images.h"
#include "ioct/proto/connection.h"
#include "ioct/proto/frame_codec.h"
#include "ioct/proto/protocol_version.h"

namespace ioct::host::service {
namespace {

using namespace std::chrono_literals;
using ioct::proto::Connection;

OperatorServerOptions LocalOptions() {
  OperatorServerOptions options;
  options.endpoint = "tcp:127.0.0.1:0";
  options.hello_timeout = 300ms;
  return options;
}

// Connects to `server` as an operator client; with `hello`, exchanges the Hellos.
Connection Connect(const OperatorServer& server, bool hello = true) {
  auto endpoint = ioct::proto::Endpoint::Parse(server.endpoint());
  REQUIRE(endpoint.ok());
  auto connection = Connection::Connect(endpoint.value(), ioct::proto::kMaxOperatorStreamBytes, 2000ms);
  REQUIRE(connection.ok());
  Connection client = std::move(connection.value());
  client.set_max_send_bytes(ioct::proto::kMaxOperatorCommandBytes);
  ioct::v1::HostToOperator first;
  REQUIRE(client.Receive(&first, 2000ms).ok());
  REQUIRE(first.has_hello());
  CHECK(first.hello().role() == ioct::v1::ROLE_HOST);
  if (hello) {
    ioct::v1::OperatorToHost ours;
    ours.mutable_hello()->set_protocol_version(ioct::proto::kProtocolVersion);
    ours.mutable_hello()->set_role(ioct::v1::ROLE_OPERATOR);
    ours.mutable_hello()->set_name("operator_server_test");
    REQUIRE(client.Send(ours).ok());
  }
  return client;
}

// Receives messages until one of the wanted kind arrives (states may come in between).
ioct::v1::HostToOperator ReceiveUntil(Connection* client, ioct::v1::HostToOperator::BodyCase wanted) {
  const auto deadline = std::chrono::steady_clock::now() + 3s;
  while (std::chrono::steady_clock::now() < deadline) {
    ioct::v1::HostToOperator message;
    const auto status = client->Receive(&message, 200ms);
    if (status.ok() && message.body_case() == wanted) return message;
    if (!status.ok() && status.code() != ioct::proto::LinkCode::kTimeout) {
      FAIL("receive failed: " << status.ToString());
    }
  }
  FAIL("nothing of the wanted kind within 3 s");
  return {};
}

// Waits until `condition` holds or 3 s pass.
template <typename Condition>
bool Eventually(Condition condition) {
  const auto deadline = std::chrono::steady_clock::now() + 3s;
  while (std::chrono::steady_clock::now() < deadline) {
    if (condition()) return true;
    std::this_thread::sleep_for(10ms);
  }
  return condition();
}

ioct::v1::OperatorToHost ImageCommand(std::uint64_t id) {
  ioct::v1::OperatorToHost message;
  message.mutable_command()->set_command_id(id);
  message.mutable_command()->mutable_image()->set_kind(ioct::v1::IMAGE_KIND_AXIAL_PROJECTION);
  message.mutable_command()->mutable_image()->set_max_width_px(64);
  return message;
}

TEST_CASE("OperatorServer streams the state to a client, hands over its command and sends the reply") {
  OperatorServer server(LocalOptions(), {});
  ioct::v1::ServiceState state;
  state.set_sequence(1);
  state.set_workflow_state("wait_for_target");
  server.PublishState(state);  // before the client: it gets the latest on connecting
  Connection client = Connect(server);
  auto received = ReceiveUntil(&client, ioct::v1::HostToOperator::kState);
  CHECK(received.state().workflow_state() == "wait_for_target");
  state.set_sequence(2);
  state.set_workflow_state("aborted");
  server.PublishState(state);
  received = ReceiveUntil(&client, ioct::v1::HostToOperator::kState);
  CHECK(received.state().sequence() == 2);

  REQUIRE(client.Send(ImageCommand(41)).ok());
  std::vector<ReceivedCommand> commands;
  REQUIRE(Eventually([&] { return server.WaitForCommands(100ms, &commands); }));
  REQUIRE(commands.size() == 1);
  CHECK(commands[0].command.command_id() == 41);
  CHECK(commands[0].command.image().max_width_px() == 64);

  // The service's answer: an image from a snapshot, over the same link.
  ImageSnapshot snapshot;
  snapshot.volume_id = 3;
  snapshot.projection = cv::Mat(100, 1000, CV_32F, cv::Scalar(128.0f));
  snapshot.projection_spacing_x_um = 2.5;
  snapshot.projection_spacing_y_um = 25.0;
  ioct::v1::CommandReply reply;
  reply.set_command_id(41);
  reply.set_ok(true);
  reply.set_outcome(ioct::v1::COMMAND_OUTCOME_DONE);
  std::string why;
  REQUIRE(MakeOperatorImage(snapshot, commands[0].command.image(), reply.mutable_image(), &why));
  server.Reply(commands[0].client_id, reply);
  received = ReceiveUntil(&client, ioct::v1::HostToOperator::kReply);
  CHECK(received.reply().command_id() == 41);
  CHECK(received.reply().image().width_px() == 64);
  CHECK(received.reply().image().height_px() == 6);  // 100 * 64 / 1000 = 6.4
  CHECK(received.reply().image().data().size() == 64u * 6u);
  CHECK(server.client_count() == 1);
  CHECK(server.clients_dropped() == 0);
}

TEST_CASE("OperatorServer drops a client that sends garbage and goes on serving the others") {
  OperatorServer server(LocalOptions(), {});
  Connection good = Connect(server);
  Connection bad = Connect(server);
  REQUIRE(Eventually([&] { return server.client_count() == 2; }));
  const unsigned char garbage[] = {0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01};  // a varint longer than 5 bytes
  REQUIRE(::send(bad.fd(), garbage, sizeof(garbage), MSG_NOSIGNAL) == static_cast<ssize_t>(sizeof(garbage)));
  REQUIRE(Eventually([&] { return server.clients_dropped() == 1; }));
  CHECK(server.client_count() == 1);
  ioct::v1::HostToOperator message;
  const auto status = bad.Receive(&message, 1000ms);
  CHECK(status.code() == ioct::proto::LinkCode::kClosed);  // the server closed it

  REQUIRE(good.Send(ImageCommand(7)).ok());
  std::vector<ReceivedCommand> commands;
  REQUIRE(Eventually([&] { return server.WaitForCommands(100ms, &commands); }));
  CHECK(commands.at(0).command.command_id() == 7);
}

TEST_CASE("OperatorServer drops clients without a proper Hello and counts an orderly leave as none") {
  OperatorServer server(LocalOptions(), {});
  {
    Connection early = Connect(server, false);
    REQUIRE(early.Send(ImageCommand(1)).ok());  // a command before Hello
    REQUIRE(Eventually([&] { return server.clients_dropped() == 1; }));
  }
  {
    Connection wrong_role = Connect(server, false);
    ioct::v1::OperatorToHost hello;
    hello.mutable_hello()->set_protocol_version(ioct::proto::kProtocolVersion);
    hello.mutable_hello()->set_role(ioct::v1::ROLE_CONTROLLER);
    REQUIRE(wrong_role.Send(hello).ok());
    REQUIRE(Eventually([&] { return server.clients_dropped() == 2; }));
  }
  {
    Connection silent = Connect(server, false);  // never says Hello: dropped after hello_timeout
    REQUIRE(Eventually([&] { return server.clients_dropped() == 3; }));
  }
  {
    Connection polite = Connect(server);
    REQUIRE(Eventually([&] { return server.client_count() == 1; }));
  }  // closed at a frame boundary
  REQUIRE(Eventually([&] { return server.client_count() == 0; }));
  CHECK(server.clients_dropped() == 3);
  std::vector<ReceivedCommand> commands;
  CHECK_FALSE(server.WaitForCommands(10ms, &commands));  // nothing from the dropped ones was handed over
}

TEST_CASE("OperatorServer refuses clients beyond max_clients and Wake() ends a wait") {
  OperatorServerOptions options = LocalOptions();
  options.max_clients = 1;
  OperatorServer server(options, {});
  Connection first = Connect(server);
  REQUIRE(Eventually([&] { return server.client_count() == 1; }));
  auto endpoint = ioct::proto::Endpoint::Parse(server.endpoint());
  auto second = Connection::Connect(endpoint.value(), ioct::proto::kMaxOperatorStreamBytes, 2000ms);
  REQUIRE(second.ok());
  ioct::v1::HostToOperator message;
  CHECK(second.value().Receive(&message, 2000ms).code() == ioct::proto::LinkCode::kClosed);
  CHECK(server.client_count() == 1);

  std::thread waker([&] {
    std::this_thread::sleep_for(50ms);
    server.Wake();
  });
  std::vector<ReceivedCommand> commands;
  const auto start = std::chrono::steady_clock::now();
  CHECK_FALSE(server.WaitForCommands(5000ms, &commands));
  CHECK(std::chrono::steady_clock::now() - start < 2s);
  waker.join();
}

TEST_CASE("OperatorServer says which endpoint it cannot listen on") {
  OperatorServer first(LocalOptions(), {});
  OperatorServerOptions same = LocalOptions();
  same.endpoint = first.endpoint();
  CHECK_THROWS_WITH_AS(OperatorServer(same, {}), doctest::Contains("cannot listen"), std::runtime_error);
  OperatorServerOptions bad = LocalOptions();
  bad.max_clients = 0;
  CHECK_THROWS_WITH_AS(OperatorServer(bad, {}), doctest::Contains("max_clients = 0; expected [1, 64]"),
                       std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host::service
