#pragma once
/// @file MockJointBus: an in-memory JointBus for unit tests and benchmarks of the cyclic path. Each
/// joint enables one tick after it is asked to, follows the setpoint with a configurable lag of whole
/// ticks, and can be told to fault, lose its TPDO, offset its measured position (following error), go
/// bus-off or raise the contact input. No heap after construction. Not thread-safe.

#include <array>
#include <cstddef>

#include "ioct/firmware/joint_bus.h"

namespace ioct::firmware {

class MockJointBus final : public JointBus {
 public:
  /// `initial_q_um`: the joints' positions at power-on (joint_count entries, Q, um).
  explicit MockJointBus(std::size_t joint_count, const double* initial_q_um = nullptr, int lag_ticks = 1);

  std::size_t joint_count() const override { return joint_count_; }
  void Read(TimePoint now, std::span<JointFeedback> feedback) override;
  bool bus_off() const override { return bus_off_; }
  bool contact_detected() const override { return contact_; }
  void Write(JointPower power, std::span<const double> q_setpoint_um) override;
  void ResetFaults() override;

  // ---- fault injection ----
  void InjectFault(std::size_t joint, FaultCode fault) { fault_[joint] = fault; }
  void SetBusOff(bool bus_off) { bus_off_ = bus_off; }
  void SetContact(bool contact) { contact_ = contact; }
  /// A drive whose fault reset does not take: after ResetFaults() it reports no latched fault but never
  /// reaches operation enabled (a CiA 402 drive that stays in Fault).
  void SetStuckInFault(std::size_t joint, bool stuck) { stuck_[joint] = stuck; }
  /// Adds `offset_um` to joint's measured position (simulates a stalled axis).
  void SetMeasuredOffset(std::size_t joint, double offset_um) { offset_um_[joint] = offset_um; }

  // ---- what the controller did ----
  JointPower last_power() const { return power_; }
  double last_setpoint_um(std::size_t joint) const { return setpoint_um_[joint]; }
  double position_um(std::size_t joint) const { return position_um_[joint]; }
  int reset_count() const { return reset_count_; }
  std::size_t writes() const { return writes_; }

 private:
  static constexpr std::size_t kMaxLag = 8;
  std::size_t joint_count_;
  int lag_ticks_;
  std::array<double, kMaxJoints> position_um_{};
  std::array<double, kMaxJoints> setpoint_um_{};
  std::array<double, kMaxJoints> offset_um_{};
  std::array<FaultCode, kMaxJoints> fault_{};
  std::array<bool, kMaxJoints> enabled_{};
  std::array<bool, kMaxJoints> stuck_{};
  std::array<std::array<double, kMaxJoints>, kMaxLag> history_{};  // setpoints of the last ticks
  std::size_t history_head_ = 0;
  JointPower power_ = JointPower::kDisabled;
  bool bus_off_ = false;
  bool contact_ = false;
  int reset_count_ = 0;
  std::size_t writes_ = 0;
};

}  // namespace ioct::firmware
