#include "ioct/firmware/canopen_joint_bus.h"

#include <array>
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
  drive.master_node_id = config.controller_node_id;
  drive.master_heartbeat_timeout = config.drive_supervision_timeout;
  drive.rpdo_timeout = config.drive_rpdo_timeout;
  // Quick stop, not fault: the drive brakes on its own quick-stop ramp (a controlled stop of the needle)
  // whatever its fault reaction 0x605E is; the controller latches the stop itself (docs/safety.md).
  drive.abort_connection_option = ioct::drivers::AbortConnectionOption::kQuickStop;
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

CanopenJointBus::CanopenJointBus(const ControllerConfig& config, hal::CanBus& bus)
    : period_(config.period) {
  ioct::drivers::CanopenNetworkOptions options;
  options.heartbeat_node_id = config.controller_node_id;
  options.heartbeat_period = config.controller_heartbeat_period;
  network_ = std::make_unique<ioct::drivers::CanopenNetwork>(bus, options);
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

ioct::drivers::DriverStatus CanopenJointBus::Shutdown(hal::Clock& clock,
                                                      std::chrono::milliseconds stop_timeout) {
  using ioct::drivers::DriverCode;
  using ioct::drivers::DriverStatus;
  using ioct::drivers::PowerState;
  std::array<JointFeedback, kMaxJoints> feedback{};
  std::array<double, kMaxJoints> unused_setpoints{};
  const TimePoint start = clock.Now();
  TimePoint deadline = start;
  DriverStatus first;
  while (true) {
    Read(clock.Now(), std::span<JointFeedback>(feedback.data(), drive_count_));
    // Done when no power stage is on any more (a drive never heard from, kUnknown, is not waited for).
    int powered = 0;
    for (std::size_t i = 0; i < drive_count_; ++i) {
      const PowerState state = drives_[i]->power_state();
      if (state != PowerState::kSwitchOnDisabled && state != PowerState::kFault &&
          state != PowerState::kNotReadyToSwitchOn && state != PowerState::kUnknown) {
        ++powered;
      }
    }
    if (powered == 0) break;
    if (clock.Now() - start >= stop_timeout) {
      first =
          DriverStatus::Format(DriverCode::kTimeout, "%d drive(s) still powered %lld ms after the quick stop",
                               powered, static_cast<long long>(stop_timeout.count()));
      break;
    }
    Write(JointPower::kQuickStop, std::span<const double>(unused_setpoints.data(), drive_count_));
    deadline += period_;
    clock.SleepUntil(deadline);
  }
  const DriverStatus released = network_->ReleaseDrives(clock);
  return first.ok() ? released : first;
}

void CanopenJointBus::Read(TimePoint now, std::span<JointFeedback> feedback) {
  last_read_ = now;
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
    feedback[i].emcy_error_code = drive.faulted() ? drive.fault_emcy_code() : 0;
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
  if (!network_->SendHeartbeat(last_read_).ok()) ++send_failures_;
}

void CanopenJointBus::ResetFaults() {
  bus_off_seen_ = network_->bus_state() == hal::CanBusState::kBusOff;
  for (std::size_t i = 0; i < drive_count_; ++i) drives_[i]->RequestFaultReset();
}

}  // namespace ioct::firmware
