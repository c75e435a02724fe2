#pragma once
/// @file The motion profile along one straight Cartesian segment, sampled at the controller's fixed
/// period. Acceleration-limited (trapezoidal velocity): |a| <= the segment's max_accel_um_per_s2, the
/// speed never above the segment's max_speed_um_per_s, and, for a segment that expects tissue contact,
/// never above contact_speed_um_per_s from contact_arc_length_um on: the profile brakes beforehand so
/// that it arrives at the contact point at exactly the contact speed (or slower when the segment is too
/// short to go faster). When contact is detected earlier the cap switches at once: the profile starts
/// braking to the contact speed at the maximum deceleration in the same tick.
/// Every segment starts and ends at rest (no blending across corners): the simplest profile whose
/// limits can be proven, and the paper's t_A / t_B moves stop between them anyway. The end point is
/// reached exactly (the last sample is the segment's end point, bit for bit).
///
/// Frames and units: points p_R (tip in the robot frame R), um; arc length s along the segment, um;
/// speeds um/s; accelerations um/s^2; time in seconds (double) inside the 1-D profile.
///
/// No heap allocation, bounded work (at most kMaxPieces pieces): safe for the cyclic path.

#include <array>
#include <chrono>
#include <cstdint>

#include "ioct/firmware/motion_types.h"

namespace ioct::firmware {

/// One constant-acceleration piece of a 1-D profile s(t).
struct ProfilePiece {
  double start_time_s = 0.0;
  double duration_s = 0.0;
  double start_arc_um = 0.0;
  double start_speed_um_per_s = 0.0;
  double accel_um_per_s2 = 0.0;
};

/// The speed cap along the arc of a segment: `max_speed` before `contact_arc_um`, `contact_speed` at and
/// after it (contact_arc_um < 0: no contact expected; contact_active: the contact cap applies already).
struct ArcLimits {
  double length_um = 0.0;
  double max_speed_um_per_s = 0.0;
  double max_accel_um_per_s2 = 0.0;
  double contact_arc_um = -1.0;
  double contact_speed_um_per_s = 0.0;
  bool contact_active = false;
};

/// A time-optimal 1-D profile from a current arc length and speed to rest, made of up to kMaxPieces
/// constant-acceleration pieces. Value type, no heap.
class ArcProfile {
 public:
  static constexpr int kMaxPieces = 8;

  /// From (arc_um, speed_um_per_s) to rest at limits.length_um under `limits`. Preconditions (from a
  /// validated segment and a state produced by this class): finite values, accel > 0, speed >= 0,
  /// arc <= length, and the remaining length suffices to stop at the given acceleration.
  void Plan(double arc_um, double speed_um_per_s, const ArcLimits& limits);
  /// From (arc_um, speed_um_per_s) to rest at `decel_um_per_s2` (> 0), as fast as possible.
  void PlanStop(double arc_um, double speed_um_per_s, double decel_um_per_s2);

  struct Sample {
    double arc_um = 0.0;
    double speed_um_per_s = 0.0;
    double accel_um_per_s2 = 0.0;
  };
  /// The profile `time_s` after the planned start; the end state for time_s >= duration_s().
  Sample At(double time_s) const;
  double duration_s() const { return duration_s_; }
  double end_arc_um() const { return end_arc_um_; }
  int piece_count() const { return piece_count_; }

 private:
  void Reset(double arc_um, double speed_um_per_s);
  void Add(double duration_s, double accel_um_per_s2);
  double Block(double start_speed, double end_speed, double distance_um, double cap, double accel);

  std::array<ProfilePiece, kMaxPieces> pieces_{};
  int piece_count_ = 0;
  double start_arc_um_ = 0.0;
  double start_speed_um_per_s_ = 0.0;
  // Running end of the pieces added so far.
  double cursor_time_s_ = 0.0;
  double cursor_arc_um_ = 0.0;
  double cursor_speed_um_per_s_ = 0.0;
  double duration_s_ = 0.0;
  double end_arc_um_ = 0.0;
};

/// Generates the setpoints of one segment at a fixed period, with contact switching, controlled stop
/// (pause) and resume. Thread safety: owned by the cyclic thread.
class ProfileGenerator {
 public:
  /// `period`: the cycle period (> 0, checked).
  explicit ProfileGenerator(std::chrono::nanoseconds period);

  /// Starts `segment` at rest at its start point. Precondition: a validated segment.
  void Start(const Segment& segment);
  /// Tissue contact detected: from now on the contact speed caps the motion (no-op when the segment
  /// expects no contact or the cap applies already).
  void OnContactDetected();
  /// Controlled stop at `decel_um_per_s2` (at least the segment's own acceleration is used, so a stop
  /// never overshoots the end point); then holds. No-op when already stopping or stopped.
  void RequestStop(double decel_um_per_s2);
  /// Continues a stopped segment from rest. No-op unless stopped.
  void Resume();

  struct Step {
    Vec3 p_R_um = Vec3::Zero();  ///< setpoint of the tip
    double arc_length_um = 0.0;  ///< along the segment from its start
    double speed_um_per_s = 0.0;
    double accel_um_per_s2 = 0.0;
    bool finished = false;  ///< the end point is reached (HOLD: its time is over)
    bool stopped = false;   ///< at rest after RequestStop
  };
  /// Advances by one period and returns the new setpoint. After finishing, returns the end point.
  Step Advance();

  bool active() const { return active_; }
  bool finished() const { return finished_; }
  bool stopping_or_stopped() const { return stopping_; }
  /// The contact speed cap applies (contact detected or the contact point passed).
  bool contact_phase() const { return limits_.contact_active; }
  const Segment& segment() const { return segment_; }
  /// The current setpoint's state (as returned by the last Advance, or the start after Start).
  const Step& current() const { return current_; }

 private:
  void Replan();
  double period_s_;
  Segment segment_;
  Vec3 direction_R_ = Vec3::Zero();
  ArcLimits limits_;
  ArcProfile profile_;
  std::int64_t ticks_since_plan_ = 0;
  std::int64_t hold_ticks_ = 0;
  bool active_ = false;
  bool finished_ = false;
  bool stopping_ = false;
  Step current_;
};

}  // namespace ioct::firmware
