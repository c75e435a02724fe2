#include "ioct/host/service/plan_stages.h"

#include <doctest/doctest.h>

#include "ioct/host/trajectory_planner.h"

namespace ioct::host::service {
namespace {

using ioct::host::FromPoint3Um;

// A plan of `phases`, segment n from (n, 0, 0) to (n + 1, 0, 0) mm.
ioct::v1::Plan PlanOf(std::uint64_t id, const std::vector<ioct::v1::Phase>& phases) {
  ioct::v1::Plan plan;
  plan.set_plan_id(id);
  for (std::size_t n = 0; n < phases.size(); ++n) {
    auto* segment = plan.add_segments();
    segment->set_sequence_number(static_cast<std::uint32_t>(n + 1));
    segment->set_phase(phases[n]);
    *segment->mutable_start_r_um() = ioct::host::ToPoint3Um({1000.0 * n, 0.0, 0.0});
    *segment->mutable_end_r_um() = ioct::host::ToPoint3Um({1000.0 * (n + 1), 0.0, 0.0});
  }
  return plan;
}

constexpr auto kFree = ioct::v1::PHASE_FREE_SPACE;
constexpr auto kApproach = ioct::v1::PHASE_APPROACH;
constexpr auto kInsertion = ioct::v1::PHASE_INSERTION;

TEST_CASE("StagedStops stops once at J and once before contact") {
  StagedStops stops(true, true);
  const ioct::v1::Plan first = PlanOf(1, {kFree, kApproach, kInsertion});
  CHECK(stops.NextStopIsJ(first));
  CHECK(stops.NextStop(first) == 1);
  stops.MarkStopped(true);
  // The re-plan at J may start with a small t_A: the stop before contact follows the approach.
  const ioct::v1::Plan at_j = PlanOf(2, {kFree, kApproach, kInsertion});
  CHECK(!stops.NextStopIsJ(at_j));
  CHECK(stops.NextStop(at_j) == 2);
  stops.MarkStopped(false);
  CHECK(stops.NextStop(PlanOf(3, {kApproach, kInsertion})) == 0);
}

TEST_CASE("StagedStops makes no stop unstaged, in a one-segment plan or without contact") {
  CHECK(StagedStops(false, true).NextStop(PlanOf(1, {kFree, kApproach, kInsertion})) == 0);
  StagedStops stops(true, true);
  CHECK(stops.NextStop(PlanOf(1, {kFree})) == 0);
  stops.MarkStopped(true);
  CHECK(stops.NextStop(PlanOf(2, {kFree, kApproach})) == 0);  // no insertion follows
  StagedStops j_only(true, false);
  j_only.MarkStopped(true);
  CHECK(j_only.NextStop(PlanOf(2, {kApproach, kInsertion})) == 0);
}

TEST_CASE("PlanSegments cuts a plan, renumbers it and ends its target at the last segment") {
  const ioct::v1::Plan plan = PlanOf(4, {kFree, kApproach, kInsertion});
  const ioct::v1::Plan head = PlanSegments(plan, 0, 1, 4);
  CHECK(head.plan_id() == 4);
  REQUIRE(head.segments_size() == 1);
  CHECK(FromPoint3Um(head.target_r_um()) == Eigen::Vector3d(1000.0, 0.0, 0.0));
  const ioct::v1::Plan rest = PlanSegments(plan, 1, 3, 9);
  CHECK(rest.plan_id() == 9);
  REQUIRE(rest.segments_size() == 2);
  CHECK(rest.segments(0).sequence_number() == 1);
  CHECK(rest.segments(1).sequence_number() == 2);
  CHECK(rest.segments(0).phase() == kApproach);
  CHECK(FromPoint3Um(rest.target_r_um()) == Eigen::Vector3d(3000.0, 0.0, 0.0));
}

TEST_CASE("StraightPlan goes through the waypoints and skips those within 0.5 um") {
  const ioct::v1::Plan plan =
      StraightPlan(3, ioct::v1::PHASE_RETRACT, {0.0, 0.0, 0.0},
                   {{0.2, 0.0, 0.0}, {100.0, 0.0, 0.0}, {100.0, 50.0, 0.0}}, 1000.0, 5000.0);
  CHECK(plan.plan_id() == 3);
  REQUIRE(plan.segments_size() == 2);
  CHECK(plan.segments(0).phase() == ioct::v1::PHASE_RETRACT);
  CHECK(plan.segments(1).sequence_number() == 2);
  CHECK(FromPoint3Um(plan.segments(1).start_r_um()) == Eigen::Vector3d(100.0, 0.0, 0.0));
  CHECK(plan.segments(0).max_speed_um_per_s() == 1000.0);
  CHECK(plan.segments(0).contact_arc_length_um() == -1.0);
  CHECK(FromPoint3Um(plan.target_r_um()) == Eigen::Vector3d(100.0, 50.0, 0.0));
}

}  // namespace
}  // namespace ioct::host::service
