#include "ioct/drivers/io_module.h"

#include <array>
#include <stdexcept>
#include <string>

namespace ioct::drivers {

void IoModuleOptions::Validate() const {
  if (stale_timeout.count() < 20 || stale_timeout.count() > 10000) {
    throw std::invalid_argument("IoModuleOptions: stale_timeout " + std::to_string(stale_timeout.count()) +
                                " ms outside 20..10000 ms");
  }
}

IoModule::IoModule(hal::ModbusPort& port, const hal::Clock& clock, IoModuleOptions options)
    : port_(port), clock_(clock), options_((options.Validate(), options)) {}

DriverStatus IoModule::Open() {
  if (!port_.connected()) {
    if (const hal::HalStatus status = port_.Connect(); !status.ok()) {
      return DriverStatus::FromHal(status, "I/O module connect");
    }
  }
  std::array<std::uint16_t, io_map::kInputRegisterCount> registers{};
  if (const hal::HalStatus status = port_.ReadInputRegisters(0, registers); !status.ok()) {
    return DriverStatus::FromHal(status, "I/O module identification");
  }
  if (registers[io_map::kRegisterDeviceId] != io_map::kDeviceId) {
    return DriverStatus::Format(
        DriverCode::kDevice, "%.*s: device id 0x%04X in input register %u, expected 0x%04X",
        static_cast<int>(port_.Name().size()), port_.Name().data(), registers[io_map::kRegisterDeviceId],
        io_map::kRegisterDeviceId, io_map::kDeviceId);
  }
  return DriverStatus::Ok();
}

DriverStatus IoModule::Poll(IoModuleState& state) {
  const hal::TimePoint now = clock_.Now();
  state = last_;
  state.valid = false;
  state.sample_time = now;
  const auto fail = [&](const DriverStatus& status) {
    last_ = state;
    return status;
  };
  if (!port_.connected()) {
    if (const DriverStatus status = Open(); !status.ok()) return fail(status);
  }
  std::array<std::uint8_t, io_map::kInputCount> inputs{};
  if (const hal::HalStatus status = port_.ReadDiscreteInputs(0, inputs); !status.ok()) {
    return fail(DriverStatus::FromHal(status, "I/O module inputs"));
  }
  std::array<std::uint16_t, 1> counter{};
  if (const hal::HalStatus status = port_.ReadInputRegisters(io_map::kRegisterAliveCounter, counter);
      !status.ok()) {
    return fail(DriverStatus::FromHal(status, "I/O module alive counter"));
  }
  state.approval_pressed = inputs[io_map::kInputPedalApproval] != 0;
  state.dead_man_pressed = inputs[io_map::kInputPedalDeadMan] != 0;
  state.estop_chain_closed = inputs[io_map::kInputEstopChainClosed] != 0;
  if (!have_counter_ || counter[0] != state.alive_counter) {
    counter_changed_ = now;
    have_counter_ = true;
  }
  state.alive_counter = counter[0];
  if (now - counter_changed_ > options_.stale_timeout) {
    last_ = state;
    return DriverStatus::Format(DriverCode::kDevice,
                                "I/O module alive counter stuck at %u for more than %lld ms",
                                state.alive_counter, static_cast<long long>(options_.stale_timeout.count()));
  }
  state.valid = true;
  last_ = state;
  return DriverStatus::Ok();
}

DriverStatus IoModule::SetOutput(std::uint16_t coil, bool on) {
  if (coil >= io_map::kCoilCount) {
    return DriverStatus::Format(DriverCode::kInvalidArgument, "I/O module coil %u outside 0..%u", coil,
                                io_map::kCoilCount - 1);
  }
  if (!port_.connected()) {
    if (const DriverStatus status = Open(); !status.ok()) return status;
  }
  if (const hal::HalStatus status = port_.WriteCoil(coil, on); !status.ok()) {
    return DriverStatus::FromHal(status, "I/O module output");
  }
  return DriverStatus::Ok();
}

}  // namespace ioct::drivers
