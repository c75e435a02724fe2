#pragma once
/// @file CiA 402 operations over SDO, for bring-up and homing (not the cyclic path): reading the state,
/// walking the power state machine to operation enabled or back, and profile-position moves with the
/// new-set-point handshake (0x6060 = 1; controlword bit 4 rising edge, statusword bit 12 acknowledge,
/// bit 10 target reached). Blocking, with timeouts; poll period 5 ms.

#include <chrono>
#include <cstdint>

#include "ioct/drivers/cia402.h"
#include "ioct/drivers/driver_status.h"
#include "ioct/drivers/joint_scaling.h"
#include "ioct/drivers/sdo_client.h"
#include "ioct/hal/clock.h"

namespace ioct::drivers {

/// Reads 0x6041 and decodes the power state.
DriverStatus ReadPowerState(SdoClient& sdo, PowerState& state, std::uint16_t& statusword);

/// Writes controlwords until the drive reaches `target` (fault reset first when it is in fault and
/// `reset_fault`), waiting up to `timeout` in total. kFault when the drive is in fault and !reset_fault,
/// kTimeout naming the state it is stuck in.
DriverStatus DrivePowerTo(SdoClient& sdo, hal::Clock& clock, PowerTarget target, bool reset_fault,
                          std::chrono::milliseconds timeout);

struct ProfileMoveOptions {
  double velocity_um_per_s = 1000.0;          ///< 0x6081, > 0
  double acceleration_um_per_s2 = 10'000.0;   ///< 0x6083 and 0x6084, > 0
  std::chrono::milliseconds timeout{30'000};  ///< for the whole move, > 0
  /// Throws std::invalid_argument naming the field and the accepted range.
  void Validate() const;
};

/// Moves the (already operation-enabled) drive to `target_um` in profile position mode: 0x6060 = 1,
/// 0x6081/0x6083/0x6084, 0x607A, controlword 0x1F (new set-point, absolute), waits for the acknowledge,
/// 0x0F, then waits for target reached and reads 0x6064 into `reached_um`. kFault if the drive faults
/// meanwhile, kTimeout if it does not arrive in time, kInvalidArgument for a non-finite target.
DriverStatus ProfilePositionMove(SdoClient& sdo, hal::Clock& clock, const JointScaling& scaling,
                                 double target_um, const ProfileMoveOptions& options, double& reached_um);

}  // namespace ioct::drivers
