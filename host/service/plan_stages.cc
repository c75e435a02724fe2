#include "ioct/host/service/plan_stages.h"

#include <string>

#include "ioct/host/trajectory_planner.h"
#include "ioct/proto/check.h"

namespace ioct::host::service {

bool StagedStops::NextStopIsJ(const ioct::v1::Plan& plan) const {
  return !stopped_at_j_ && plan.segments_size() > 0 && plan.segments(0).phase() == ioct::v1::PHASE_FREE_SPACE;
}

int StagedStops::NextStop(const ioct::v1::Plan& plan) const {
  if (!staged_ || plan.segments_size() < 2) return 0;
  if (NextStopIsJ(plan)) return 1;
  if (stopped_before_contact_ || !stop_before_contact_) return 0;
  int before_contact = 0;
  while (before_contact < plan.segments_size() &&
         (plan.segments(before_contact).phase() == ioct::v1::PHASE_FREE_SPACE ||
          plan.segments(before_contact).phase() == ioct::v1::PHASE_APPROACH)) {
    ++before_contact;
  }
  const bool contact_follows = before_contact > 0 && before_contact < plan.segments_size() &&
                               plan.segments(before_contact).phase() == ioct::v1::PHASE_INSERTION;
  return contact_follows ? before_contact : 0;
}

ioct::v1::Plan PlanSegments(const ioct::v1::Plan& plan, int from, int to, std::uint64_t plan_id) {
  IOCT_CHECK(0 <= from && from < to && to <= plan.segments_size(),
             "PlanSegments: [" + std::to_string(from) + ", " + std::to_string(to) + ") of a plan of " +
                 std::to_string(plan.segments_size()) + " segments");
  ioct::v1::Plan part = plan;
  part.set_plan_id(plan_id);
  part.mutable_segments()->DeleteSubrange(to, plan.segments_size() - to);
  part.mutable_segments()->DeleteSubrange(0, from);
  for (int i = 0; i < part.segments_size(); ++i) part.mutable_segments(i)->set_sequence_number(i + 1);
  *part.mutable_target_r_um() = part.segments(part.segments_size() - 1).end_r_um();
  return part;
}

ioct::v1::Plan StraightPlan(std::uint64_t plan_id, ioct::v1::Phase phase, const Eigen::Vector3d& start_R_um,
                            const std::vector<Eigen::Vector3d>& waypoints_R_um, double speed_um_per_s,
                            double accel_um_per_s2) {
  ioct::v1::Plan plan;
  plan.set_plan_id(plan_id);
  Eigen::Vector3d from = start_R_um;
  std::uint32_t sequence = 1;
  for (const Eigen::Vector3d& to : waypoints_R_um) {
    if ((to - from).norm() < 0.5) continue;  // nothing to move
    ioct::v1::TrajectorySegment* segment = plan.add_segments();
    segment->set_sequence_number(sequence++);
    segment->set_phase(phase);
    *segment->mutable_start_r_um() = ioct::host::ToPoint3Um(from);
    *segment->mutable_end_r_um() = ioct::host::ToPoint3Um(to);
    segment->set_max_speed_um_per_s(speed_um_per_s);
    segment->set_max_accel_um_per_s2(accel_um_per_s2);
    segment->set_contact_arc_length_um(-1.0);  // no contact expected
    from = to;
  }
  *plan.mutable_target_r_um() = ioct::host::ToPoint3Um(from);
  return plan;
}

}  // namespace ioct::host::service
