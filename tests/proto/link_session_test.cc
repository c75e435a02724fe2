// A host-side client and a controller-side server exchange a whole session over TCP loopback:
// Hello both ways, a Plan, Heartbeats, and ControllerState replies, with validation on the server.
#include <doctest/doctest.h>

#include <thread>

#include "ioct/proto/connection.h"
#include "ioct/proto/heartbeat.h"
#include "ioct/proto/motion_validation.h"
#include "ioct/proto/protocol_version.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::proto {

using std::chrono::milliseconds;

TEST_CASE("Host client and controller server exchange Hello, a Plan, Heartbeats and ControllerState") {
  auto listening = Listener::Listen(Endpoint::Parse("tcp:127.0.0.1:0").value(), kMaxMotionMessageBytes);
  REQUIRE(listening.ok());
  Listener listener = std::move(listening.value());
  int heartbeats_seen = 0;
  std::uint64_t plan_seen = 0;

  std::thread controller([&] {
    auto accepted = listener.Accept(milliseconds(2000));
    REQUIRE(accepted.ok());
    Connection& c = accepted.value();
    HeartbeatSequence sequence;
    ioct::v1::HostToController in;
    REQUIRE(c.Receive(&in, milliseconds(2000)).ok());
    REQUIRE(in.has_hello());
    REQUIRE(ValidateHostToController(in, &sequence).ok());
    ioct::v1::ControllerToHost hello;
    hello.mutable_hello()->set_protocol_version(kProtocolVersion);
    hello.mutable_hello()->set_role(ioct::v1::ROLE_CONTROLLER);
    REQUIRE(c.Send(hello).ok());
    for (;;) {
      const LinkStatus status = c.Receive(&in, milliseconds(2000));
      if (status.code() == LinkCode::kClosed) break;
      REQUIRE_MESSAGE(status.ok(), status.ToString());
      REQUIRE(ValidateHostToController(in, &sequence).ok());
      ioct::v1::ControllerToHost state;
      state.mutable_state()->set_operating_state(ioct::v1::OPERATING_STATE_ENABLED);
      if (in.has_heartbeat()) ++heartbeats_seen;
      if (in.has_plan()) {
        plan_seen = in.plan().plan_id();
        state.mutable_state()->set_active_plan_id(plan_seen);
        state.mutable_state()->set_is_busy(true);
      }
      REQUIRE(c.Send(state).ok());
    }
  });

  auto connected = Connection::Connect(listener.endpoint(), kMaxMotionMessageBytes, milliseconds(2000));
  REQUIRE(connected.ok());
  Connection host = std::move(connected.value());
  ioct::v1::HostToController out;
  out.mutable_hello()->set_protocol_version(kProtocolVersion);
  out.mutable_hello()->set_role(ioct::v1::ROLE_HOST);
  REQUIRE(host.Send(out).ok());
  ioct::v1::ControllerToHost reply;
  REQUIRE(host.Receive(&reply, milliseconds(2000)).ok());
  REQUIRE(reply.has_hello());
  CHECK(ValidateHello(reply.hello(), ioct::v1::ROLE_CONTROLLER).ok());

  HeartbeatSender sender(milliseconds(1));
  for (int n = 0; n < 3; ++n) {
    out.Clear();
    while (!sender.Due(std::chrono::steady_clock::now(), out.mutable_heartbeat())) std::this_thread::yield();
    REQUIRE(host.Send(out).ok());
    REQUIRE(host.Receive(&reply, milliseconds(2000)).ok());
    CHECK(reply.state().operating_state() == ioct::v1::OPERATING_STATE_ENABLED);
  }
  out.Clear();
  auto* plan = out.mutable_plan();
  plan->set_plan_id(77);
  plan->set_approval_token("approved");
  auto* segment = plan->add_segments();
  segment->set_sequence_number(1);
  segment->set_phase(ioct::v1::PHASE_FREE_SPACE);
  segment->mutable_start_r_um();
  segment->mutable_end_r_um()->set_x_um(250.0);
  segment->set_max_speed_um_per_s(500.0);
  segment->set_max_accel_um_per_s2(1000.0);
  segment->set_contact_arc_length_um(-1.0);
  REQUIRE(host.Send(out).ok());
  REQUIRE(host.Receive(&reply, milliseconds(2000)).ok());
  CHECK(reply.state().active_plan_id() == 77);
  CHECK(reply.state().is_busy());
  host.Close();
  controller.join();
  CHECK(heartbeats_seen == 3);
  CHECK(plan_seen == 77);
}

}  // namespace ioct::proto
