#pragma once
// The controller's side of the motion link for the tests' fake controllers (controller_client_test.cc,
// host_service_io/controller_robot_link_test.cc): a listener on a free loopback port, and the link's
// opening (the host's Hello taken, the controller's Hello sent). What each fake does after it is its own.

#include <doctest/doctest.h>

#include <chrono>
#include <memory>
#include <optional>
#include <string>

#include "ioct/proto/connection.h"
#include "ioct/proto/frame_codec.h"
#include "ioct/proto/protocol_version.h"

namespace ioct::testing {

// A listener for one host on tcp:127.0.0.1 (any free port).
inline std::unique_ptr<proto::Listener> ListenForHost() {
  auto listener =
      proto::Listener::Listen(proto::Endpoint::Parse("tcp:127.0.0.1:0").value(), proto::kMaxMotionMessageBytes);
  REQUIRE(listener.ok());
  return std::make_unique<proto::Listener>(std::move(listener.value()));
}

// Accepts the host within 3 s, takes its Hello within 2 s and answers as controller `name`; nullopt when a
// step fails (the host never came, sent something else, or left).
inline std::optional<proto::Connection> AcceptAsController(proto::Listener& listener,
                                                           const std::string& name = "fake-controller") {
  using namespace std::chrono_literals;
  auto accepted = listener.Accept(3000ms);
  if (!accepted.ok()) return std::nullopt;
  proto::Connection link = std::move(accepted.value());
  ioct::v1::HostToController in;
  if (!link.Receive(&in, 2000ms).ok() || !in.has_hello()) return std::nullopt;
  ioct::v1::ControllerToHost hello;
  hello.mutable_hello()->set_protocol_version(proto::kProtocolVersion);
  hello.mutable_hello()->set_role(ioct::v1::ROLE_CONTROLLER);
  hello.mutable_hello()->set_name(name);
  if (!link.Send(hello).ok()) return std::nullopt;
  return link;
}

}  // namespace ioct::testing
