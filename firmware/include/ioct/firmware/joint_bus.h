#pragma once
/// @file JointBus: the controller's view of its drives, one call at the start of a tick (receive,
/// supervise, report) and one at its end (power targets and setpoints out). Implementations:
/// CanopenJointBus (CiA 402 drives over CANopen, canopen_joint_bus.h) and the mocks of the unit tests.
/// Joint positions are in Q space, um, in the order of ControllerConfig::joints.

#include <cstddef>
#include <cstdint>
#include <span>

#include "ioct/firmware/fault.h"
#include "ioct/firmware/motion_types.h"

namespace ioct::firmware {

/// What one joint reported this tick.
struct JointFeedback {
  double position_um = 0.0;            ///< measured joint position (CiA 402 0x6064 scaled), Q
  bool has_position = false;           ///< a position was received at least once
  bool enabled = false;                ///< CiA 402 "operation enabled" (0x6041)
  FaultCode fault = FaultCode::kNone;  ///< latched drive-side fault (kDriveFault, kDriveSilent, kTpdoLost)
  /// With a latched fault, the error code of the drive's first EMCY since the last fault reset (CiA 301),
  /// 0 when it sent none.
  std::uint16_t emcy_error_code = 0;
};

/// Power target for all joints.
enum class JointPower : std::uint8_t {
  kDisabled,   ///< power stage off (E-stop, not yet enabled)
  kEnabled,    ///< operation enabled, following the setpoints (CSP)
  kQuickStop,  ///< CiA 402 quick stop: the drives stop on their own ramp
};

/// Thread safety: owned by the cyclic thread. Implementations never allocate or block in Read/Write.
class JointBus {
 public:
  virtual ~JointBus() = default;
  virtual std::size_t joint_count() const = 0;
  /// Start of a tick: receives what arrived, supervises at `now`, fills `feedback` (joint_count()
  /// entries, in joint order).
  virtual void Read(TimePoint now, std::span<JointFeedback> feedback) = 0;
  /// The bus is bus-off (nothing can be sent).
  virtual bool bus_off() const = 0;
  /// A contact input (drive digital input or force sensor on the bus) reads "tissue contact".
  virtual bool contact_detected() const = 0;
  /// End of a tick: sets the power target and, for enabled joints, the position setpoints (Q, um,
  /// joint_count() entries), then sends them.
  virtual void Write(JointPower power, std::span<const double> q_setpoint_um) = 0;
  /// Clears latched drive faults (CiA 402 fault reset); a persisting cause latches again.
  virtual void ResetFaults() = 0;
};

}  // namespace ioct::firmware
