#include "ioct/firmware/plan_acceptance.h"

#include <doctest/doctest.h>

#include <chrono>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

using namespace ioct::firmware;

namespace {

const ioct::proto::ApprovalKey& Key() {
  static const ioct::proto::ApprovalKey key = ioct::proto::ApprovalKey::FromHex(std::string(64, 'a'));
  return key;
}

constexpr std::uint64_t kNonce = 0x5eed5eed12345678;  // "this controller start"
const TimePoint kNow{std::chrono::seconds(100)};        // the controller's clock at arrival
constexpr std::int64_t kNowNs = 100'000'000'000;

void SetPoint(ioct::v1::Point3Um* p, double x, double y, double z) {
  p->set_x_um(x);
  p->set_y_um(y);
  p->set_z_um(z);
}

// FREE_SPACE (0,0,0) -> (400,300,0), then APPROACH down 500 um with contact at 300 um.
ioct::v1::Plan ValidPlan(std::uint64_t id) {
  ioct::v1::Plan plan;
  plan.set_plan_id(id);
  ioct::v1::TrajectorySegment* lateral = plan.add_segments();
  lateral->set_sequence_number(1);
  lateral->set_phase(ioct::v1::PHASE_FREE_SPACE);
  SetPoint(lateral->mutable_start_r_um(), 0, 0, 0);
  SetPoint(lateral->mutable_end_r_um(), 400, 300, 0);
  lateral->set_max_speed_um_per_s(1000);
  lateral->set_max_accel_um_per_s2(5000);
  lateral->set_contact_arc_length_um(-1);
  ioct::v1::TrajectorySegment* approach = plan.add_segments();
  approach->set_sequence_number(2);
  approach->set_phase(ioct::v1::PHASE_APPROACH);
  SetPoint(approach->mutable_start_r_um(), 400, 300, 0);
  SetPoint(approach->mutable_end_r_um(), 400, 300, 500);
  approach->set_max_speed_um_per_s(400);
  approach->set_max_accel_um_per_s2(4000);
  approach->set_contact_arc_length_um(300);
  approach->set_contact_speed_um_per_s(50);
  ioct::proto::SignPlan(&plan, {kNonce, kNowNs + 10'000'000'000}, Key());  // valid for 10 s
  return plan;
}

// Signs again what the plan now says (its nonce and expiry included).
void Resign(ioct::v1::Plan* plan) {
  ioct::proto::SignPlan(plan, {plan->approval_nonce(), plan->approval_expires_controller_ns()}, Key());
}

struct Acceptance {
  PlanAcceptor acceptor{DefaultControllerConfig(), Key(), kNonce};
  std::unique_ptr<PlanSegments> out = std::make_unique<PlanSegments>();
  PlanVerdict Accept(const ioct::v1::Plan& plan, TimePoint now = kNow) {
    return acceptor.Accept(plan, now, out.get());
  }
};

}  // namespace

TEST_CASE("PlanAcceptor accepts an approved plan within limits and converts every segment") {
  Acceptance a;
  const PlanVerdict verdict = a.Accept(ValidPlan(1));
  REQUIRE_MESSAGE(verdict.accepted(), verdict.message);
  CHECK(a.out->plan_id == 1);
  REQUIRE(a.out->segment_count == 2);
  CHECK(a.out->segments[0].phase == Phase::kFreeSpace);
  CHECK_FALSE(a.out->segments[0].expects_contact());
  CHECK(a.out->segments[1].end_R_um == Vec3(400, 300, 500));
  CHECK(a.out->segments[1].contact_arc_length_um == 300.0);
  CHECK(a.out->segments[1].contact_speed_um_per_s == 50.0);
}

TEST_CASE("PlanAcceptor refuses a plan approved for another controller start as REPLAY") {
  // What a restart looks like to a recorded plan: the new start drew another nonce.
  Acceptance a;
  ioct::v1::Plan plan = ValidPlan(20);
  plan.set_approval_nonce(kNonce + 1);
  Resign(&plan);
  PlanVerdict verdict = a.Accept(plan);
  CHECK(verdict.code == ioct::v1::REJECT_CODE_REPLAY);
  CHECK(verdict.message.find("another controller start") != std::string::npos);
  plan.set_approval_nonce(0);  // a plan that carries no nonce
  Resign(&plan);
  CHECK(a.Accept(plan).code == ioct::v1::REJECT_CODE_REPLAY);
  // The same recorded plan, accepted by the start it was approved for, is refused by the next one.
  const ioct::v1::Plan recorded = ValidPlan(21);
  REQUIRE(a.Accept(recorded).accepted());
  PlanAcceptor restarted(DefaultControllerConfig(), Key(), kNonce ^ 0xffff);
  auto out = std::make_unique<PlanSegments>();
  CHECK(restarted.Accept(recorded, kNow, out.get()).code == ioct::v1::REJECT_CODE_REPLAY);
  CHECK_THROWS_AS(PlanAcceptor(DefaultControllerConfig(), Key(), 0), std::invalid_argument);
}

TEST_CASE("PlanAcceptor refuses an expired approval and one that lasts longer than allowed") {
  Acceptance a;
  const ioct::v1::Plan plan = ValidPlan(30);  // expires at 110 s
  PlanVerdict verdict = a.Accept(plan, kNow + std::chrono::seconds(11));
  CHECK(verdict.code == ioct::v1::REJECT_CODE_NOT_APPROVED);
  CHECK(verdict.message.find("expired 1000 ms ago") != std::string::npos);
  ioct::v1::Plan forever = ValidPlan(31);
  forever.set_approval_expires_controller_ns(kNowNs + 61'000'000'000);  // 61 s > 60 s default
  Resign(&forever);
  verdict = a.Accept(forever);
  CHECK(verdict.code == ioct::v1::REJECT_CODE_NOT_APPROVED);
  CHECK(verdict.message.find("max_approval_validity_ms = 60000") != std::string::npos);
  forever.set_approval_expires_controller_ns(std::numeric_limits<std::int64_t>::max());
  Resign(&forever);
  CHECK(a.Accept(forever).code == ioct::v1::REJECT_CODE_NOT_APPROVED);
  ioct::v1::Plan past = ValidPlan(32);
  past.set_approval_expires_controller_ns(std::numeric_limits<std::int64_t>::min());
  Resign(&past);
  CHECK(a.Accept(past).code == ioct::v1::REJECT_CODE_NOT_APPROVED);
  // Moving the expiry or the nonce after signing breaks the token.
  ioct::v1::Plan extended = ValidPlan(33);
  extended.set_approval_expires_controller_ns(extended.approval_expires_controller_ns() + 1);
  CHECK(a.Accept(extended).code == ioct::v1::REJECT_CODE_NOT_APPROVED);
  // Within its validity, at its last nanosecond, it runs.
  CHECK(a.Accept(ValidPlan(34), kNow + std::chrono::seconds(10)).accepted());
}

TEST_CASE("PlanAcceptor rejects an unapproved plan as NOT_APPROVED") {
  Acceptance a;
  ioct::v1::Plan plan = ValidPlan(2);
  plan.clear_approval_token();
  PlanVerdict verdict = a.Accept(plan);
  CHECK(verdict.code == ioct::v1::REJECT_CODE_NOT_APPROVED);
  CHECK(verdict.message.find("no approval token") != std::string::npos);
  plan = ValidPlan(2);
  plan.mutable_segments(1)->mutable_end_r_um()->set_z_um(520);  // changed after approval
  verdict = a.Accept(plan);
  CHECK(verdict.code == ioct::v1::REJECT_CODE_NOT_APPROVED);
  CHECK(verdict.message.find("does not match") != std::string::npos);
}

TEST_CASE("PlanAcceptor rejects a replayed plan id or token as REPLAY") {
  Acceptance a;
  REQUIRE(a.Accept(ValidPlan(3)).accepted());
  PlanVerdict verdict = a.Accept(ValidPlan(3));
  CHECK(verdict.code == ioct::v1::REJECT_CODE_REPLAY);
  CHECK(verdict.message.find("plan 3") != std::string::npos);
  CHECK(a.acceptor.accepted_plan_count() == 1);
}

TEST_CASE("PlanAcceptor rejects malformed plans as INVALID_MESSAGE with the validator's reason") {
  Acceptance a;
  ioct::v1::Plan plan = ValidPlan(4);
  plan.mutable_segments(1)->set_sequence_number(1);
  Resign(&plan);
  const PlanVerdict verdict = a.Accept(plan);
  CHECK(verdict.code == ioct::v1::REJECT_CODE_INVALID_MESSAGE);
  CHECK(verdict.message.find("plan 4") != std::string::npos);
}

TEST_CASE("PlanAcceptor rejects a point outside the workspace and names axis, value and box") {
  Acceptance a;
  ioct::v1::Plan plan = ValidPlan(5);
  plan.mutable_segments(1)->mutable_end_r_um()->set_z_um(6000);
  plan.mutable_segments(1)->set_contact_arc_length_um(300);
  Resign(&plan);
  const PlanVerdict verdict = a.Accept(plan);
  CHECK(verdict.code == ioct::v1::REJECT_CODE_OUT_OF_LIMITS);
  CHECK(verdict.message.find(
            "segment 2 (APPROACH): end_R_um.z = 6000 um lies outside the workspace [-5000, 5000]") !=
        std::string::npos);
}

TEST_CASE("PlanAcceptor rejects a point beyond a joint limit and names the joint") {
  ControllerConfig config = DefaultControllerConfig();
  config.joints[1].max_position_um = 200.0;  // y stage shorter than the workspace
  PlanAcceptor acceptor(config, Key(), kNonce);
  auto out = std::make_unique<PlanSegments>();
  const PlanVerdict verdict = acceptor.Accept(ValidPlan(6), kNow, out.get());
  CHECK(verdict.code == ioct::v1::REJECT_CODE_OUT_OF_LIMITS);
  CHECK(verdict.message.find("joint y (node 2) at 300 um, outside its limits [-10000, 200]") !=
        std::string::npos);
}

TEST_CASE("PlanAcceptor rejects speeds and accelerations above the phase maxima") {
  Acceptance a;
  ioct::v1::Plan plan = ValidPlan(7);
  plan.mutable_segments(1)->set_max_speed_um_per_s(600);  // APPROACH limit 500
  Resign(&plan);
  PlanVerdict verdict = a.Accept(plan);
  CHECK(verdict.code == ioct::v1::REJECT_CODE_OUT_OF_LIMITS);
  CHECK(verdict.message.find("max_speed_um_per_s = 600 exceeds the APPROACH limit of 500 um/s") !=
        std::string::npos);
  plan = ValidPlan(8);
  plan.mutable_segments(0)->set_max_accel_um_per_s2(20000);  // FREE_SPACE limit 10000
  Resign(&plan);
  verdict = a.Accept(plan);
  CHECK(verdict.message.find("max_accel_um_per_s2 = 20000 exceeds the FREE_SPACE limit of 10000") !=
        std::string::npos);
}

TEST_CASE("PlanAcceptor rejects a contact speed above the configured maximum") {
  Acceptance a;
  ioct::v1::Plan plan = ValidPlan(9);
  plan.mutable_segments(1)->set_contact_speed_um_per_s(150);  // max_contact_speed_um_per_s 100
  Resign(&plan);
  const PlanVerdict verdict = a.Accept(plan);
  CHECK(verdict.code == ioct::v1::REJECT_CODE_OUT_OF_LIMITS);
  CHECK(verdict.message.find("contact_speed_um_per_s = 150 exceeds max_contact_speed_um_per_s = 100") !=
        std::string::npos);
}

TEST_CASE("A rejected plan does not consume its id") {
  Acceptance a;
  ioct::v1::Plan plan = ValidPlan(10);
  plan.mutable_segments(1)->set_max_speed_um_per_s(600);
  Resign(&plan);
  CHECK_FALSE(a.Accept(plan).accepted());
  CHECK(a.Accept(ValidPlan(10)).accepted());
}
