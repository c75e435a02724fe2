#include "stage_model.h"

#include <algorithm>
#include <cmath>

namespace ioct::tools {

void StageModel::Step(double setpoint_counts, double dt_s) {
  if (dt_s <= 0.0) return;
  // Exact first-order response over dt, then the speed limit.
  const double alpha = 1.0 - std::exp(-dt_s / lag_s_);
  double step = (setpoint_counts - position_) * alpha;
  const double limit = max_speed_ * dt_s;
  step = std::clamp(step, -limit, limit);
  position_ += step;
  velocity_ = step / dt_s;
}

void ProfileGenerator::Start(double from_counts, double to_counts, double speed, double acceleration,
                             double deceleration) {
  if (done_) {
    setpoint_ = from_counts;
    velocity_ = 0.0;
  }
  target_ = to_counts;
  speed_ = std::max(speed, 1.0);
  acceleration_ = std::max(acceleration, 1.0);
  deceleration_ = std::max(deceleration, 1.0);
  done_ = false;
}

void ProfileGenerator::Halt() {
  const double stopping = velocity_ * velocity_ / (2.0 * deceleration_);
  target_ = setpoint_ + (velocity_ >= 0 ? stopping : -stopping);
  done_ = false;
}

double ProfileGenerator::Step(double dt_s) {
  if (done_ || dt_s <= 0.0) return setpoint_;
  const double remaining = target_ - setpoint_;
  const double direction = remaining >= 0 ? 1.0 : -1.0;
  // Largest speed from which we can still stop at the target, capped by the profile speed.
  const double reachable = std::sqrt(2.0 * deceleration_ * std::abs(remaining));
  const double desired = direction * std::min(speed_, reachable);
  const double change = desired - velocity_;
  const double rate = (std::abs(desired) < std::abs(velocity_) ? deceleration_ : acceleration_) * dt_s;
  velocity_ += std::clamp(change, -rate, rate);
  double next = setpoint_ + velocity_ * dt_s;
  if ((target_ - next) * direction <= 0.0 || std::abs(target_ - next) < 0.5) {
    next = target_;
    velocity_ = 0.0;
    done_ = true;
  }
  setpoint_ = next;
  return setpoint_;
}

}  // namespace ioct::tools
