#pragma once
/// @file The controller's motion vocabulary: points, phases and trajectory segments as the cyclic path
/// holds them (plain values, no heap), converted once from the protobuf messages by plan acceptance.
///
/// Frames and units: points are p_R (needle tip in the robot base frame R), micrometres; speeds um/s,
/// accelerations um/s^2; durations std::chrono.

#include <Eigen/Core>
#include <chrono>
#include <cstddef>
#include <cstdint>

namespace ioct::firmware {

/// Monotonic time (the clock of ioct::hal::Clock and std::chrono::steady_clock).
using TimePoint = std::chrono::steady_clock::time_point;

/// A point or vector in R, um. Fixed size: never allocates.
using Vec3 = Eigen::Vector3d;

/// Robot axes (the stage axes are the axes of R).
enum class Axis : std::uint8_t { kX = 0, kY = 1, kZ = 2 };

/// Motion phase of a segment (mirrors ioct.v1.Phase; proto values 1..5).
enum class Phase : std::uint8_t { kFreeSpace, kApproach, kInsertion, kRetract, kHold };

/// Number of phases that move (all but kHold): the size of the per-phase limit table.
inline constexpr std::size_t kMovingPhaseCount = 4;
/// Index of a moving phase in the per-phase limit table. Precondition: phase != kHold.
inline constexpr std::size_t PhaseIndex(Phase phase) { return static_cast<std::size_t>(phase); }
/// "FREE_SPACE", "APPROACH", "INSERTION", "RETRACT", "HOLD" (the proto enum names without prefix).
const char* PhaseName(Phase phase);

/// Largest number of joints a controller drives (X, Y, Z).
inline constexpr std::size_t kMaxJoints = 3;
/// Largest number of segments of one plan (equals ioct::proto::kMaxSegmentsPerPlan, checked in
/// plan_acceptance.cc).
inline constexpr std::size_t kMaxSegments = 64;

/// One straight Cartesian segment of a plan, validated.
struct Segment {
  std::uint32_t sequence_number = 0;
  Phase phase = Phase::kFreeSpace;
  Vec3 start_R_um = Vec3::Zero();
  Vec3 end_R_um = Vec3::Zero();
  double max_speed_um_per_s = 0.0;   ///< > 0 except HOLD
  double max_accel_um_per_s2 = 0.0;  ///< > 0 except HOLD
  /// Arc length from the start where tissue contact is expected; < 0: none expected.
  double contact_arc_length_um = -1.0;
  /// Speed at and after contact, (0, max_speed_um_per_s] when contact is expected.
  double contact_speed_um_per_s = 0.0;
  std::chrono::milliseconds hold_duration{0};  ///< HOLD only

  double length_um() const { return (end_R_um - start_R_um).norm(); }
  bool expects_contact() const { return contact_arc_length_um >= 0.0; }
};

/// A plan as the cyclic path executes it: a fixed-capacity array of segments. Trivially copyable
/// apart from Eigen's aligned members; copied by value through the command queue.
struct PlanSegments {
  std::uint64_t plan_id = 0;
  std::size_t segment_count = 0;
  Segment segments[kMaxSegments];
};

}  // namespace ioct::firmware
