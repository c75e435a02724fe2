#pragma once
/// @file Motor/stage model of one simulated joint and the trapezoidal profile generator of profile
/// position mode. Everything in encoder counts and seconds (the drive's own units).

#include <cstdint>

namespace ioct::tools {

/// A velocity-limited first-order lag: the stage follows its set-point with time constant `lag_s`,
/// never faster than `max_speed_counts_per_s`.
class StageModel {
 public:
  StageModel(double lag_s, double max_speed_counts_per_s)
      : lag_s_(lag_s), max_speed_(max_speed_counts_per_s) {}
  /// Advances by `dt_s` towards `setpoint_counts`.
  void Step(double setpoint_counts, double dt_s);
  double position_counts() const { return position_; }
  double velocity_counts_per_s() const { return velocity_; }
  void Place(double position_counts) {
    position_ = position_counts;
    velocity_ = 0.0;
  }

 private:
  double lag_s_;
  double max_speed_;
  double position_ = 0.0;
  double velocity_ = 0.0;
};

/// A trapezoidal (acceleration-limited) point-to-point profile: the set-point moves from where it is
/// to the target with at most `speed` and `acceleration` / `deceleration` (counts/s, counts/s^2).
class ProfileGenerator {
 public:
  void Start(double from_counts, double to_counts, double speed, double acceleration, double deceleration);
  /// Stops as fast as the deceleration allows (halt / quick stop).
  void Halt();
  /// Advances by `dt_s`; returns the set-point.
  double Step(double dt_s);
  bool done() const { return done_; }
  double setpoint_counts() const { return setpoint_; }
  void Place(double counts) {
    setpoint_ = counts;
    target_ = counts;
    velocity_ = 0.0;
    done_ = true;
  }

 private:
  double setpoint_ = 0.0;
  double target_ = 0.0;
  double velocity_ = 0.0;
  double speed_ = 1.0;
  double acceleration_ = 1.0;
  double deceleration_ = 1.0;
  bool done_ = true;
};

}  // namespace ioct::tools
