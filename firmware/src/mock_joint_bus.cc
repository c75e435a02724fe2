#include "ioct/firmware/mock_joint_bus.h"

#include <string>

#include "ioct/proto/check.h"

namespace ioct::firmware {

MockJointBus::MockJointBus(std::size_t joint_count, const double* initial_q_um, int lag_ticks)
    : joint_count_(joint_count), lag_ticks_(lag_ticks) {
  IOCT_CHECK(joint_count <= kMaxJoints && lag_ticks >= 1 && lag_ticks <= static_cast<int>(kMaxLag),
             "joint_count = " + std::to_string(joint_count) + ", lag_ticks = " + std::to_string(lag_ticks));
  for (std::size_t i = 0; i < joint_count_; ++i) {
    position_um_[i] = initial_q_um != nullptr ? initial_q_um[i] : 0.0;
    setpoint_um_[i] = position_um_[i];
    fault_[i] = FaultCode::kNone;
    for (auto& entry : history_) entry[i] = position_um_[i];
  }
}

void MockJointBus::Read(TimePoint /*now*/, std::span<JointFeedback> feedback) {
  // The drives moved to the setpoint written lag_ticks ago (CSP follows the commanded position).
  const std::size_t source = (history_head_ + kMaxLag - static_cast<std::size_t>(lag_ticks_) + 1) % kMaxLag;
  for (std::size_t i = 0; i < joint_count_; ++i) {
    if (enabled_[i] && fault_[i] == FaultCode::kNone && !bus_off_) position_um_[i] = history_[source][i];
    feedback[i].position_um = position_um_[i] + offset_um_[i];
    feedback[i].has_position = true;
    feedback[i].enabled = enabled_[i];
    feedback[i].fault = fault_[i];
  }
}

void MockJointBus::Write(JointPower power, std::span<const double> q_setpoint_um) {
  ++writes_;
  power_ = power;
  history_head_ = (history_head_ + 1) % kMaxLag;
  for (std::size_t i = 0; i < joint_count_; ++i) {
    const bool can_enable = fault_[i] == FaultCode::kNone && !bus_off_ && !stuck_[i];
    enabled_[i] = power == JointPower::kEnabled && can_enable;
    setpoint_um_[i] = q_setpoint_um[i];
    history_[history_head_][i] = enabled_[i] ? q_setpoint_um[i] : position_um_[i];
  }
}

void MockJointBus::ResetFaults() {
  ++reset_count_;
  for (std::size_t i = 0; i < joint_count_; ++i) fault_[i] = FaultCode::kNone;
}

}  // namespace ioct::firmware
