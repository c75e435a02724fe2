#pragma once
/// @file The parts of a plan that staged execution runs one at a time (workflow.h, navigation_session.h):
/// the stop at J after the free-space part t_A, and the stop at the end of the approach just before the
/// insertion (contact); the plan cut into such parts; and a straight plan through waypoints (jogs,
/// retraction) for the operator to approve.
///
/// Frames and units: R = robot base, um (motion.proto).

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "ioct/v1/motion.pb.h"

namespace ioct::host::service {

/// The stops of one navigation's staged execution. Each stop is made once: J (after the first FREE_SPACE
/// segment of the first plan), then the end of the free-space and approach segments that precede the
/// INSERTION (the re-plan at J may start with a small t_A).
class StagedStops {
 public:
  /// `staged` false: no stops. `stop_before_contact`: also stop before the insertion.
  StagedStops(bool staged, bool stop_before_contact)
      : staged_(staged), stop_before_contact_(stop_before_contact) {}

  /// The index of the first segment after `plan`'s next stop, or 0 where it has none.
  int NextStop(const ioct::v1::Plan& plan) const;
  /// The next stop of `plan` (NextStop > 0) is J.
  bool NextStopIsJ(const ioct::v1::Plan& plan) const;
  /// Records that the robot stopped at J (`at_j`) or before contact.
  void MarkStopped(bool at_j) { (at_j ? stopped_at_j_ : stopped_before_contact_) = true; }

 private:
  bool staged_;
  bool stop_before_contact_;
  bool stopped_at_j_ = false;
  bool stopped_before_contact_ = false;
};

/// Segments [from, to) of `plan` as plan `plan_id`, renumbered from 1, with the target at the end of the
/// last. Preconditions: 0 <= from < to <= plan.segments_size().
ioct::v1::Plan PlanSegments(const ioct::v1::Plan& plan, int from, int to, std::uint64_t plan_id);

/// A plan through `waypoints_R_um` from `start_R_um`, one segment per waypoint (waypoints within 0.5 um of
/// the previous point are skipped: nothing to move), all of `phase` (FREE_SPACE or RETRACT: no contact), at
/// `speed_um_per_s` and `accel_um_per_s2`. Unsigned (the operator approves it). No segments when there is
/// nothing to move.
ioct::v1::Plan StraightPlan(std::uint64_t plan_id, ioct::v1::Phase phase, const Eigen::Vector3d& start_R_um,
                            const std::vector<Eigen::Vector3d>& waypoints_R_um, double speed_um_per_s,
                            double accel_um_per_s2);

}  // namespace ioct::host::service
