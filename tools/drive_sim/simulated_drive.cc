#include "simulated_drive.h"

#include <cmath>

#include "ioct/drivers/emcy.h"
#include "ioct/drivers/sdo_abort.h"

namespace ioct::tools {

using drivers::PowerState;
namespace od = drivers::od;
namespace sw = drivers::statusword;
namespace abort_code = drivers::sdo_abort;

namespace {

constexpr std::uint32_t kPdoInvalid = 0x80000000u;

bool Mappable(bool receive, std::uint16_t index) {
  if (receive) {
    return index == od::kControlword || index == od::kTargetPosition || index == od::kModesOfOperation ||
           index == od::kProfileVelocity;
  }
  return index == od::kStatusword || index == od::kPositionActualValue ||
         index == od::kFollowingErrorActualValue || index == od::kModesOfOperationDisplay;
}

}  // namespace

SimulatedDrive::SimulatedDrive(const SimulatedDriveOptions& options, Emit emit)
    : options_(options),
      emit_(std::move(emit)),
      sdo_(dictionary_, options.node_id),
      stage_(options.lag_ms / 1000.0, options.max_speed_um_per_s * options.counts_per_um),
      random_(options.seed * 1000003u + options.node_id) {
  const double start_counts = options.initial_position_um * options.counts_per_um;
  stage_.Place(start_counts);
  profile_.Place(start_counts);
  csp_setpoint_counts_ = start_counts;
  DrawPositionError();
  BuildDictionary();
}

void SimulatedDrive::DrawPositionError() {
  std::normal_distribution<double> magnitude(options_.position_error_mean_um, options_.position_error_sd_um);
  std::bernoulli_distribution sign(0.5);
  position_error_um_ = std::abs(magnitude(random_)) * (sign(random_) ? 1.0 : -1.0);
  moved_since_draw_counts_ = 0.0;
}

std::uint32_t SimulatedDrive::CheckMapping(std::uint16_t mapping_index, std::uint32_t entry) const {
  const bool receive = mapping_index < 0x1A00;
  const auto index = static_cast<std::uint16_t>(entry >> 16);
  const auto sub = static_cast<std::uint8_t>(entry >> 8);
  const auto bits = static_cast<std::uint8_t>(entry);
  const ObjectEntry* object = dictionary_.Find(index, sub);
  if (object == nullptr) return abort_code::kNoObject;
  if (!Mappable(receive, index)) return abort_code::kNotMappable;
  if (bits != object->value.size() * 8) return abort_code::kIncompatible;
  return 0;
}

void SimulatedDrive::BuildDictionary() {
  const std::uint8_t node = options_.node_id;
  auto& d = dictionary_;
  d = ObjectDictionary();
  d.AddU32(od::kDeviceType, 0, od::kDeviceTypeCia402Servo, Access::kConstant);
  d.AddU8(od::kErrorRegister, 0, 0, Access::kReadOnly);
  d.AddString(0x1008, 0, "ioct-drive-sim CiA 402 servo", Access::kConstant);  // device name (segmented)
  d.AddString(0x1009, 0, "sim-1", Access::kConstant);
  d.AddString(0x100A, 0, "0.1.0", Access::kConstant);
  d.AddString(0x2100, 0, "axis",
              Access::kReadWrite);  // manufacturer-specific: axis label (segmented download)
  d.AddU16(od::kHeartbeatProducerTime, 0, options_.heartbeat_ms, Access::kReadWrite).after_write = [this] {
    next_heartbeat_ = now_;
  };
  // Consumer heartbeat time (CiA 301): one entry, (node id << 16) | ms; 0 = not used. Writing it
  // restarts the supervision, which begins with that node's next heartbeat.
  d.AddU8(od::kConsumerHeartbeatTime, 0, 1, Access::kConstant);
  ObjectEntry& consumer = d.AddU32(od::kConsumerHeartbeatTime, 1, 0, Access::kReadWrite);
  consumer.on_write = [](std::span<const std::uint8_t> v) -> std::uint32_t {
    return (drivers::ReadU32(v.data()) >> 24) != 0 ? abort_code::kInvalidValue : 0u;  // bits 24..31 reserved
  };
  consumer.after_write = [this] {
    master_heartbeat_seen_ = false;
    ClearCommunicationError(heartbeat_error_);
  };
  master_heartbeat_seen_ = false;
  heartbeat_error_ = false;
  rpdo_deadline_armed_ = {};
  rpdo_error_ = false;
  d.AddU8(od::kIdentity, 0, 4, Access::kConstant);
  d.AddU32(od::kIdentity, 1, 0x000010C7, Access::kConstant);  // vendor id (simulation)
  d.AddU32(od::kIdentity, 2, 0x00000402, Access::kConstant);  // product code
  d.AddU32(od::kIdentity, 3, 0x00010000, Access::kConstant);  // revision
  d.AddU32(od::kIdentity, 4, static_cast<std::uint32_t>(options_.seed << 8 | node), Access::kConstant);
  for (int n = 0; n < 2; ++n) {
    // RPDO n+1 and TPDO n+1 communication and mapping. Defaults: RPDO1/TPDO1 valid, event-driven.
    const auto rpdo_comm = static_cast<std::uint16_t>(0x1400 + n);
    const auto tpdo_comm = static_cast<std::uint16_t>(0x1800 + n);
    const std::uint32_t rpdo_id = (drivers::cob::kRpdo1 + 0x100u * n + node) | (n == 0 ? 0 : kPdoInvalid);
    const std::uint32_t tpdo_id = (drivers::cob::kTpdo1 + 0x100u * n + node) | (n == 0 ? 0 : kPdoInvalid);
    d.AddU8(rpdo_comm, 0, 5, Access::kConstant);
    d.AddU32(rpdo_comm, 1, rpdo_id, Access::kReadWrite);
    d.AddU8(rpdo_comm, 2, 255, Access::kReadWrite);
    // Event timer (CiA 301): for an RPDO the deadline between two receptions, ms; 0 = not monitored.
    // Writing it disarms the deadline until the next reception of the RPDO.
    d.AddU16(rpdo_comm, 5, 0, Access::kReadWrite).after_write = [this, n] {
      rpdo_deadline_armed_[n] = false;
      ClearCommunicationError(rpdo_error_);
    };
    d.AddU8(tpdo_comm, 0, 5, Access::kConstant);
    d.AddU32(tpdo_comm, 1, tpdo_id, Access::kReadWrite);
    d.AddU8(tpdo_comm, 2, 255, Access::kReadWrite);
    d.AddU16(tpdo_comm, 3, 0, Access::kReadWrite);  // inhibit time, 100 us
    d.AddU16(tpdo_comm, 5, 0, Access::kReadWrite);  // event timer, ms
    for (const std::uint16_t comm : {rpdo_comm, tpdo_comm}) {
      // A valid PDO keeps its COB-ID (CiA 301: change it only while invalid).
      d.Find(comm, 1)->on_write = [this, comm](std::span<const std::uint8_t> v) -> std::uint32_t {
        const std::uint32_t next = drivers::ReadU32(v.data());
        const std::uint32_t now = dictionary_.GetU32(comm, 1);
        if ((now & kPdoInvalid) == 0 && (next & kPdoInvalid) == 0 && next != now)
          return abort_code::kInvalidValue;
        if ((next & ~kPdoInvalid) > 0x7FF) return abort_code::kInvalidValue;
        return 0;
      };
      d.Find(comm, 2)->on_write = [](std::span<const std::uint8_t> v) -> std::uint32_t {
        return (v[0] <= 240 || v[0] >= 254) ? 0 : abort_code::kInvalidValue;
      };
    }
    for (const std::uint16_t mapping :
         {static_cast<std::uint16_t>(0x1600 + n), static_cast<std::uint16_t>(0x1A00 + n)}) {
      const std::uint16_t comm = static_cast<std::uint16_t>(mapping - 0x200);
      d.AddU8(mapping, 0, 0, Access::kReadWrite);
      for (std::uint8_t sub = 1; sub <= 8; ++sub) {
        d.AddU32(mapping, sub, 0, Access::kReadWrite).on_write = [this, mapping,
                                                                  comm](std::span<const std::uint8_t> v) {
          if ((dictionary_.GetU32(comm, 1) & kPdoInvalid) == 0) return abort_code::kCannotStoreState;
          const std::uint32_t entry = drivers::ReadU32(v.data());
          return entry == 0 ? 0u : CheckMapping(mapping, entry);
        };
      }
      d.Find(mapping, 0)->on_write = [this, mapping, comm](std::span<const std::uint8_t> v) -> std::uint32_t {
        if ((dictionary_.GetU32(comm, 1) & kPdoInvalid) == 0) return abort_code::kCannotStoreState;
        if (v[0] > 8) return abort_code::kValueTooHigh;
        int bits = 0;
        for (std::uint8_t sub = 1; sub <= v[0]; ++sub) {
          const std::uint32_t entry = dictionary_.GetU32(mapping, sub);
          if (entry == 0 || CheckMapping(mapping, entry) != 0) return abort_code::kIncompatible;
          bits += static_cast<int>(entry & 0xFF);
        }
        return bits > 64 ? abort_code::kPdoTooLong : 0u;
      };
    }
  }
  // Default mappings: RPDO1 = 0x6040 + 0x607A, TPDO1 = 0x6041 + 0x6064 (both event-driven until configured).
  d.Set(0x1600, 1, 0x60400010);
  d.Set(0x1600, 2, 0x607A0020);
  d.Set(0x1600, 0, 2);
  d.Set(0x1A00, 1, 0x60410010);
  d.Set(0x1A00, 2, 0x60640020);
  d.Set(0x1A00, 0, 2);

  // Abort connection option code (CiA 402, INTEGER16): 0..3; no manufacturer-specific (negative) codes.
  d.AddU16(od::kAbortConnectionOptionCode, 0, 1, Access::kReadWrite).on_write =
      [](std::span<const std::uint8_t> v) -> std::uint32_t {
    const auto code = static_cast<std::int16_t>(drivers::ReadU16(v.data()));
    if (code < 0) return abort_code::kInvalidValue;
    return code > 3 ? abort_code::kValueTooHigh : 0u;
  };
  d.AddU16(od::kErrorCode, 0, 0, Access::kReadOnly);
  d.AddU16(od::kControlword, 0, 0, Access::kReadWrite).after_write = [this] {
    ApplyControlword(static_cast<std::uint16_t>(dictionary_.GetU32(od::kControlword, 0)));
  };
  d.AddU16(od::kStatusword, 0, 0, Access::kReadOnly);
  d.AddU16(od::kQuickStopOptionCode, 0, 2, Access::kReadWrite);
  d.AddU8(od::kModesOfOperation, 0, 0, Access::kReadWrite).on_write = [](std::span<const std::uint8_t> v) {
    const auto mode = static_cast<std::int8_t>(v[0]);
    return (mode == 0 || mode == 1 || mode == 8) ? 0u : abort_code::kInvalidValue;
  };
  d.Find(od::kModesOfOperation, 0)->after_write = [this] {
    mode_display_ = static_cast<std::int8_t>(dictionary_.GetU32(od::kModesOfOperation, 0));
    csp_setpoint_counts_ = stage_.position_counts();
    profile_.Place(stage_.position_counts());
  };
  d.AddU8(od::kModesOfOperationDisplay, 0, 0, Access::kReadOnly);
  d.AddU32(od::kPositionActualValue, 0, 0, Access::kReadOnly);
  d.AddU32(od::kFollowingErrorWindow, 0, 1000, Access::kReadWrite);
  d.AddU16(od::kFollowingErrorTimeout, 0, 10, Access::kReadWrite);
  d.AddU32(0x6067, 0, 20, Access::kReadWrite);  // position window, counts
  d.AddU32(od::kTargetPosition, 0, static_cast<std::uint32_t>(position_actual_counts()), Access::kReadWrite);
  d.AddU32(od::kProfileVelocity, 0, 10'000, Access::kReadWrite);
  d.AddU32(od::kProfileAcceleration, 0, 100'000, Access::kReadWrite);
  d.AddU32(od::kProfileDeceleration, 0, 100'000, Access::kReadWrite);
  d.AddU32(od::kFollowingErrorActualValue, 0, 0, Access::kReadOnly);
  UpdateObjects();
}

std::int32_t SimulatedDrive::position_actual_counts() const {
  return static_cast<std::int32_t>(std::lround(stage_.position_counts()));
}

double SimulatedDrive::true_position_um() const {
  return stage_.position_counts() / options_.counts_per_um + position_error_um_;
}

std::uint16_t SimulatedDrive::statusword() const {
  std::uint16_t word = drivers::PowerStateBits(power_state_) | sw::kRemote;
  if (power_state_ == PowerState::kOperationEnabled) {
    const double window = static_cast<double>(dictionary_.GetU32(0x6067, 0));
    if (mode_display_ == 1) {
      const double target = profile_.done() ? profile_.setpoint_counts() : 1e300;
      if (profile_.done() && std::abs(stage_.position_counts() - target) <= window)
        word |= sw::kTargetReached;
      if (set_point_acknowledge_) word |= sw::kSetPointAcknowledge;
    } else if (mode_display_ == 8) {
      word |= sw::kSetPointAcknowledge;  // CSP: target position followed
      if (std::abs(stage_.position_counts() - csp_setpoint_counts_) <= window) word |= sw::kTargetReached;
    }
  }
  if (following_error_) word |= sw::kFollowingError;
  return word;
}

void SimulatedDrive::UpdateObjects() {
  dictionary_.Set(od::kStatusword, 0, statusword());
  dictionary_.Set(od::kModesOfOperationDisplay, 0, static_cast<std::uint8_t>(mode_display_));
  dictionary_.Set(od::kPositionActualValue, 0, static_cast<std::uint32_t>(position_actual_counts()));
  const double setpoint = mode_display_ == 1 ? profile_.setpoint_counts() : csp_setpoint_counts_;
  dictionary_.Set(od::kFollowingErrorActualValue, 0,
                  static_cast<std::uint32_t>(
                      static_cast<std::int32_t>(std::lround(setpoint - stage_.position_counts()))));
  dictionary_.Set(od::kErrorCode, 0, error_code_);
  dictionary_.Set(od::kErrorRegister, 0, ErrorRegister());
}

void SimulatedDrive::Boot(hal::TimePoint now) {
  booted_ = true;
  last_step_ = now;
  now_ = now;
  nmt_state_ = drivers::NmtState::kPreOperational;
  power_state_ = error_code_ != 0 ? PowerState::kFault : PowerState::kSwitchOnDisabled;
  emit_(drivers::MakeHeartbeatFrame(options_.node_id, drivers::NmtState::kBootUp));
  next_heartbeat_ = now + std::chrono::milliseconds(dictionary_.GetU32(od::kHeartbeatProducerTime, 0));
  rpdo_pending_ = {};
  tpdo_sync_count_ = {};
  sdo_.Reset();
  UpdateObjects();
}

}  // namespace ioct::tools
