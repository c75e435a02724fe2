#pragma once
/// @file Validation of host -> controller messages, shared by the controller and the fuzzer.
/// Checks only what the message itself can tell (finite numbers, known phases, strictly increasing
/// sequence numbers, consistent speeds, contiguous segments). Limits that depend on the robot
/// (workspace, joint limits, per-phase maxima) are checked by the controller's own configuration.
/// Frames and units: points in the robot frame R, micrometres; speeds um/s; accelerations um/s^2.

#include <cstdint>

#include "ioct/proto/status.h"

namespace ioct::v1 {
class Hello;
class Plan;
class TrajectorySegment;
class Heartbeat;
class HostToController;
enum Role : int;
}  // namespace ioct::v1

namespace ioct::proto {

/// Largest number of segments one Plan may carry.
inline constexpr int kMaxSegmentsPerPlan = 64;
/// Segment end points may differ from the next segment's start by at most this (um).
inline constexpr double kSegmentContinuityToleranceUm = 1e-3;

/// Hello: protocol version must equal kProtocolVersion and the role must be `expected_role`.
/// kVersion or kProtocol otherwise.
LinkStatus ValidateHello(const ioct::v1::Hello& hello, ioct::v1::Role expected_role);

/// One segment: known phase, finite points, speeds/accelerations > 0 and finite (HOLD: zero length),
/// contact arc length within [0, length] or negative for none, contact speed in (0, max speed].
LinkStatus ValidateSegment(const ioct::v1::TrajectorySegment& segment);

/// A plan: plan_id != 0, a non-empty approval token, 1..kMaxSegmentsPerPlan segments each valid,
/// sequence numbers strictly increasing, each segment starting where the previous one ended.
LinkStatus ValidatePlan(const ioct::v1::Plan& plan);

/// Tracks heartbeat counters of one connection: each must be strictly greater than the last.
class HeartbeatSequence {
 public:
  LinkStatus Accept(const ioct::v1::Heartbeat& heartbeat);

 private:
  bool seen_any_ = false;
  std::uint64_t last_counter_ = 0;
};

/// Validates any HostToController envelope: exactly one body set; body validated as above.
/// Heartbeats are checked with `heartbeats` (per connection state).
LinkStatus ValidateHostToController(const ioct::v1::HostToController& message,
                                    HeartbeatSequence* heartbeats);

}  // namespace ioct::proto
