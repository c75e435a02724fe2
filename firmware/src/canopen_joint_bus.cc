#include "ioct/firmware/canopen_joint_bus.h"

#include <string>

#include "ioct/proto/check.h"

namespace ioct::firmware {

ioct::drivers::Cia402DriveConfig DriveConfigFor(const ControllerConfig& config, std::size_t joint) {
  const JointConfig& j = config.joints.at(joint);
  ioct::drivers::Cia402DriveConfig drive;
  drive.node_id = j.node_id;
  drive.scaling.counts_per_um = j.counts_per_um;
  drive.scaling.zero_um = 0.0;
  drive.min_position_um = j.min_position_um;
  drive.max_position_um = j.max_position_um;
  drive.heartbeat_producer_time = config.drive_heartbeat_period;
  drive.heartbeat_timeout = 3 * config.drive_heartbeat_period;
  drive.tpdo_timeout = config.tpdo_timeout_cycles * config.period;
  drive.following_error_window_um = 2.0 * config.following_error_limit_um;
  drive.Validate();
  return drive;
}

FaultCode FaultCodeOf(ioct::drivers::DriveFault fault) {
  using ioct::drivers::DriveFault;
  switch (fault) {
    case DriveFault::kNone:
      return FaultCode::kNone;
    case DriveFault::kDriveFault:
    case DriveFault::kEmcy:
    case DriveFault::kNmtState:
      return FaultCode::kDriveFault;
    case DriveFault::kHeartbeatLost:
      return FaultCode::kDriveSilent;
    case DriveFault::kTpdoLost:
      return FaultCode::kTpdoLost;
    case DriveFault::kFollowingError:
      return FaultCode::kFollowingError;
  }
  return FaultCode::kDriveFault;
}

CanopenJointBus::CanopenJointBus(const ControllerConfig& config, hal::CanBus& bus) : bus_(bus) {
  network_ = std::make_unique<ioct::drivers::CanopenNetwork>(bus);
  drive_count_ = config.joints.size();
  IOCT_CHECK(drive_count_ <= kMaxJoints, "joints: " + std::to_string(drive_count_));
  for (std::size_t i = 0; i < drive_count_; ++i) {
    drives_[i] = std::make_unique<ioct::drivers::Cia402Drive>(DriveConfigFor(config, i));
    network_->AddDrive(*drives_[i]);
  }
}

ioct::drivers::DriverStatus CanopenJointBus::Start(const hal::Clock& clock) {
  using ioct::drivers::NmtCommand;
  if (auto status = network_->Nmt(NmtCommand::kEnterPreOperational, 0); !status.ok()) return status;
  if (auto status = network_->ConfigureDrives(clock); !status.ok()) return status;
  return network_->StartDrives(clock.Now());
}

void CanopenJointBus::Read(TimePoint now, std::span<JointFeedback> feedback) {
  if (!supervising_) {
    // Start-up to the first tick may take longer than a TPDO timeout: supervise from the first SYNC on.
    for (std::size_t i = 0; i < drive_count_; ++i) drives_[i]->StartSupervision(now);
    supervising_ = true;
  }
  (void)network_->Poll(now);
  if (network_->bus_state() == hal::CanBusState::kBusOff) bus_off_seen_ = true;
  for (std::size_t i = 0; i < drive_count_; ++i) {
    const ioct::drivers::Cia402Drive& drive = *drives_[i];
    feedback[i].has_position = drive.has_position();
    feedback[i].position_um = drive.position_actual_um();
    feedback[i].enabled = drive.operation_enabled();
    feedback[i].fault = FaultCodeOf(drive.fault());
  }
}

bool CanopenJointBus::bus_off() const { return bus_off_seen_; }

void CanopenJointBus::Write(JointPower power, std::span<const double> q_setpoint_um) {
  using ioct::drivers::PowerTarget;
  const PowerTarget target = power == JointPower::kEnabled     ? PowerTarget::kEnabled
                             : power == JointPower::kQuickStop ? PowerTarget::kQuickStop
                                                               : PowerTarget::kDisabled;
  for (std::size_t i = 0; i < drive_count_; ++i) {
    ioct::drivers::Cia402Drive& drive = *drives_[i];
    drive.RequestPower(target);
    if (power == JointPower::kEnabled && drive.operation_enabled()) {
      // Limits were checked at plan acceptance; a refusal here keeps the previous target (counted).
      if (!drive.WriteTarget(q_setpoint_um[i]).ok()) ++send_failures_;
    }
  }
  if (!network_->SendRpdos().ok()) ++send_failures_;
  if (!network_->SendSync().ok()) ++send_failures_;
}

void CanopenJointBus::ResetFaults() {
  bus_off_seen_ = network_->bus_state() == hal::CanBusState::kBusOff;
  for (std::size_t i = 0; i < drive_count_; ++i) drives_[i]->RequestFaultReset();
}

}  // namespace ioct::firmware
