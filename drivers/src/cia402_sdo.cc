#include "ioct/drivers/cia402_sdo.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace ioct::drivers {
namespace {

constexpr auto kPollPeriod = std::chrono::milliseconds(5);

bool Reached(PowerState state, PowerTarget target) {
  switch (target) {
    case PowerTarget::kDisabled:
      return state == PowerState::kSwitchOnDisabled;
    case PowerTarget::kSwitchedOn:
      return state == PowerState::kSwitchedOn;
    case PowerTarget::kEnabled:
      return state == PowerState::kOperationEnabled;
    case PowerTarget::kQuickStop:
      return state == PowerState::kQuickStopActive || state == PowerState::kSwitchOnDisabled;
  }
  return false;
}

}  // namespace

DriverStatus ReadPowerState(SdoClient& sdo, PowerState& state, std::uint16_t& statusword) {
  const DriverStatus status = sdo.ReadU16({od::kStatusword, 0}, statusword);
  if (!status.ok()) return status;
  state = DecodePowerState(statusword);
  return DriverStatus::Ok();
}

DriverStatus DrivePowerTo(SdoClient& sdo, hal::Clock& clock, PowerTarget target, bool reset_fault,
                          std::chrono::milliseconds timeout) {
  const hal::TimePoint deadline = clock.Now() + timeout;
  std::uint16_t controlword = 0;
  PowerState state = PowerState::kUnknown;
  std::uint16_t statusword = 0;
  while (true) {
    DriverStatus status = ReadPowerState(sdo, state, statusword);
    if (!status.ok()) return status;
    if (Reached(state, target)) return DriverStatus::Ok();
    if (state == PowerState::kFault && !reset_fault) {
      return DriverStatus::Format(DriverCode::kFault,
                                  "node %u is in fault (statusword 0x%04X); reset not requested",
                                  sdo.node_id(), statusword);
    }
    if (clock.Now() > deadline) {
      return DriverStatus::Format(
          DriverCode::kTimeout, "node %u stuck in %s (statusword 0x%04X) on the way to %s", sdo.node_id(),
          PowerStateName(state), statusword,
          target == PowerTarget::kEnabled ? "operation-enabled" : "the requested state");
    }
    const std::uint16_t next = NextControlword(state, target, reset_fault, controlword);
    status = sdo.WriteU16({od::kControlword, 0}, next);
    if (!status.ok()) return status;
    controlword = next;
    clock.SleepUntil(clock.Now() + kPollPeriod);
  }
}

void ProfileMoveOptions::Validate() const {
  if (!std::isfinite(velocity_um_per_s) || velocity_um_per_s <= 0) {
    throw std::invalid_argument("ProfileMoveOptions: velocity_um_per_s " + std::to_string(velocity_um_per_s) +
                                " must be finite and > 0");
  }
  if (!std::isfinite(acceleration_um_per_s2) || acceleration_um_per_s2 <= 0) {
    throw std::invalid_argument("ProfileMoveOptions: acceleration_um_per_s2 " +
                                std::to_string(acceleration_um_per_s2) + " must be finite and > 0");
  }
  if (timeout.count() <= 0) throw std::invalid_argument("ProfileMoveOptions: timeout must be > 0 ms");
}

DriverStatus ProfilePositionMove(SdoClient& sdo, hal::Clock& clock, const JointScaling& scaling,
                                 double target_um, const ProfileMoveOptions& options, double& reached_um) {
  options.Validate();
  std::int32_t target_counts = 0;
  if (!scaling.ToCounts(target_um, target_counts)) {
    return DriverStatus::Format(DriverCode::kInvalidArgument,
                                "node %u: target %g um is not finite or outside int32 counts", sdo.node_id(),
                                target_um);
  }
  PowerState state = PowerState::kUnknown;
  std::uint16_t statusword = 0;
  DriverStatus status = ReadPowerState(sdo, state, statusword);
  if (!status.ok()) return status;
  if (state != PowerState::kOperationEnabled) {
    return DriverStatus::Format(DriverCode::kState, "node %u is %s; enable it before a profile move",
                                sdo.node_id(), PowerStateName(state));
  }
  using controlword::kCommandEnableOperation;
  using controlword::kNewSetPoint;
  status = sdo.WriteI8({od::kModesOfOperation, 0}, static_cast<std::int8_t>(OperationMode::kProfilePosition));
  if (!status.ok()) return status;
  if (status = sdo.WriteU32({od::kProfileVelocity, 0}, scaling.RateToCounts(options.velocity_um_per_s));
      !status.ok()) {
    return status;
  }
  const std::uint32_t acceleration = scaling.RateToCounts(options.acceleration_um_per_s2);
  if (status = sdo.WriteU32({od::kProfileAcceleration, 0}, acceleration); !status.ok()) return status;
  if (status = sdo.WriteU32({od::kProfileDeceleration, 0}, acceleration); !status.ok()) return status;
  if (status = sdo.WriteI32({od::kTargetPosition, 0}, target_counts); !status.ok()) return status;
  // New set-point handshake: bit 4 rising edge, wait for acknowledge (bit 12), then clear bit 4.
  if (status = sdo.WriteU16({od::kControlword, 0}, kCommandEnableOperation); !status.ok()) return status;
  if (status = sdo.WriteU16({od::kControlword, 0}, kCommandEnableOperation | kNewSetPoint); !status.ok())
    return status;
  const hal::TimePoint deadline = clock.Now() + options.timeout;
  bool acknowledged = false;
  while (true) {
    if (status = ReadPowerState(sdo, state, statusword); !status.ok()) return status;
    if (state == PowerState::kFault || state == PowerState::kFaultReactionActive) {
      return DriverStatus::Format(DriverCode::kFault,
                                  "node %u faulted during the profile move (statusword 0x%04X)",
                                  sdo.node_id(), statusword);
    }
    if (state != PowerState::kOperationEnabled) {
      return DriverStatus::Format(DriverCode::kState, "node %u left operation-enabled (%s) during the move",
                                  sdo.node_id(), PowerStateName(state));
    }
    if (!acknowledged && (statusword & statusword::kSetPointAcknowledge)) {
      acknowledged = true;
      if (status = sdo.WriteU16({od::kControlword, 0}, kCommandEnableOperation); !status.ok()) return status;
    }
    if (acknowledged && (statusword & statusword::kTargetReached) &&
        !(statusword & statusword::kSetPointAcknowledge)) {
      break;
    }
    if (clock.Now() > deadline) {
      return DriverStatus::Format(DriverCode::kTimeout, "node %u: %s within %lld ms (statusword 0x%04X)",
                                  sdo.node_id(),
                                  acknowledged ? "target not reached" : "set-point not acknowledged",
                                  static_cast<long long>(options.timeout.count()), statusword);
    }
    clock.SleepUntil(clock.Now() + kPollPeriod);
  }
  std::int32_t actual = 0;
  if (status = sdo.ReadI32({od::kPositionActualValue, 0}, actual); !status.ok()) return status;
  reached_um = scaling.ToUm(actual);
  return DriverStatus::Ok();
}

}  // namespace ioct::drivers
