#include "ioct/proto/motion_validation.h"

#include <doctest/doctest.h>

#include <limits>

#include "ioct/proto/protocol_version.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::proto {
namespace {

ioct::v1::TrajectorySegment Segment(std::uint32_t sequence, ioct::v1::Phase phase, double x0, double x1) {
  ioct::v1::TrajectorySegment s;
  s.set_sequence_number(sequence);
  s.set_phase(phase);
  s.mutable_start_r_um()->set_x_um(x0);
  s.mutable_end_r_um()->set_x_um(x1);
  s.set_max_speed_um_per_s(500.0);
  s.set_max_accel_um_per_s2(2000.0);
  s.set_contact_arc_length_um(-1.0);
  return s;
}

ioct::v1::Plan TwoSegmentPlan() {
  ioct::v1::Plan plan;
  plan.set_plan_id(9);
  plan.set_approval_token("t");
  *plan.add_segments() = Segment(1, ioct::v1::PHASE_FREE_SPACE, 0, 100);
  auto insertion = Segment(2, ioct::v1::PHASE_INSERTION, 100, 400);
  insertion.set_contact_arc_length_um(120.0);
  insertion.set_contact_speed_um_per_s(50.0);
  *plan.add_segments() = insertion;
  return plan;
}

}  // namespace

TEST_CASE("ValidatePlan accepts a contiguous plan with increasing sequence numbers") {
  CHECK(ValidatePlan(TwoSegmentPlan()).ok());
}

TEST_CASE("ValidatePlan rejects each kind of malformed plan with a reason") {
  struct Case {
    const char* name;
    void (*mutate)(ioct::v1::Plan*);
    const char* expected_text;
  };
  const Case cases[] = {
      {"zero id", [](ioct::v1::Plan* p) { p->set_plan_id(0); }, "plan_id"},
      {"no token", [](ioct::v1::Plan* p) { p->clear_approval_token(); }, "approval token"},
      {"no segments", [](ioct::v1::Plan* p) { p->clear_segments(); }, "segments"},
      {"sequence not increasing", [](ioct::v1::Plan* p) { p->mutable_segments(1)->set_sequence_number(1); },
       "strictly increase"},
      {"gap", [](ioct::v1::Plan* p) { p->mutable_segments(1)->mutable_start_r_um()->set_x_um(101); },
       "contiguous"},
      {"nan point",
       [](ioct::v1::Plan* p) {
         p->mutable_segments(0)->mutable_end_r_um()->set_y_um(std::numeric_limits<double>::quiet_NaN());
       },
       "finite"},
      {"unknown phase",
       [](ioct::v1::Plan* p) { p->mutable_segments(0)->set_phase(static_cast<ioct::v1::Phase>(77)); },
       "phase"},
      {"unspecified phase",
       [](ioct::v1::Plan* p) { p->mutable_segments(0)->set_phase(ioct::v1::PHASE_UNSPECIFIED); }, "phase"},
      {"zero speed", [](ioct::v1::Plan* p) { p->mutable_segments(0)->set_max_speed_um_per_s(0); },
       "max_speed_um_per_s"},
      {"infinite accel",
       [](ioct::v1::Plan* p) {
         p->mutable_segments(0)->set_max_accel_um_per_s2(std::numeric_limits<double>::infinity());
       },
       "max_accel_um_per_s2"},
      {"contact beyond end",
       [](ioct::v1::Plan* p) { p->mutable_segments(1)->set_contact_arc_length_um(301); }, "beyond"},
      {"contact faster than max",
       [](ioct::v1::Plan* p) { p->mutable_segments(1)->set_contact_speed_um_per_s(600); },
       "contact_speed_um_per_s"},
      {"contact on free space",
       [](ioct::v1::Plan* p) { p->mutable_segments(0)->set_contact_arc_length_um(10); },
       "only APPROACH and INSERTION"},
  };
  for (const Case& c : cases) {
    ioct::v1::Plan plan = TwoSegmentPlan();
    c.mutate(&plan);
    const LinkStatus status = ValidatePlan(plan);
    CHECK_MESSAGE(!status.ok(), c.name);
    CHECK_MESSAGE(status.message().find(c.expected_text) != std::string::npos,
                  c.name << ": " << status.message());
  }
}

TEST_CASE("A HOLD segment must not move and must have a bounded duration") {
  auto hold = Segment(1, ioct::v1::PHASE_HOLD, 5, 5);
  hold.set_hold_duration_ms(200);
  CHECK(ValidateSegment(hold).ok());
  hold.mutable_end_r_um()->set_x_um(6);
  CHECK_FALSE(ValidateSegment(hold).ok());
  hold.mutable_end_r_um()->set_x_um(5);
  hold.set_hold_duration_ms(0);
  CHECK_FALSE(ValidateSegment(hold).ok());
}

TEST_CASE("Heartbeat counters must strictly increase per connection") {
  HeartbeatSequence sequence;
  ioct::v1::Heartbeat hb;
  hb.set_counter(1);
  CHECK(sequence.Accept(hb).ok());
  hb.set_counter(2);
  CHECK(sequence.Accept(hb).ok());
  CHECK_FALSE(sequence.Accept(hb).ok());
  hb.set_counter(1);
  CHECK_FALSE(sequence.Accept(hb).ok());
}

TEST_CASE("ValidateHostToController checks the Hello's version and role and refuses an empty body") {
  HeartbeatSequence heartbeats;
  ioct::v1::HostToController message;
  CHECK(ValidateHostToController(message, &heartbeats).code() == LinkCode::kInvalid);
  message.mutable_hello()->set_protocol_version(kProtocolVersion);
  message.mutable_hello()->set_role(ioct::v1::ROLE_HOST);
  CHECK(ValidateHostToController(message, &heartbeats).ok());
  message.mutable_hello()->set_protocol_version(kProtocolVersion + 1);
  CHECK(ValidateHostToController(message, &heartbeats).code() == LinkCode::kVersion);
  message.mutable_hello()->set_protocol_version(kProtocolVersion);
  message.mutable_hello()->set_role(ioct::v1::ROLE_MICROSCOPE);
  CHECK(ValidateHostToController(message, &heartbeats).code() == LinkCode::kProtocol);
}

}  // namespace ioct::proto
