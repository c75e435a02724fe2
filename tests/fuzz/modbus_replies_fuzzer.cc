// libFuzzer target for the safety I/O module's replies (issue 14: Modbus replies). libmodbus parses
// the Modbus/TCP frames (MBAP header, function code, byte count, CRC on RTU) and hands our code the
// decoded tables; what our code interprets is the content of those replies and their failures: the
// device id at Open(), the discrete inputs (pedal, dead-man, E-stop chain) and the alive counter at
// every Poll(), over time. This target plays a peer whose every answer comes from the input, through
// IoModule (drivers/) and the controller's I/O thread step SafetyIoPoller::PollOnce (firmware/).
// The input is a sequence of records, one per Modbus call our code makes, consumed as the calls come:
//   outcome (1 byte % 8: 0..5 ok, 6 timeout, 7 I/O error, which disconnects), then for an ok read the
//   values (one byte per discrete input, kept as it is: a peer may send anything but 0/1 in our table;
//   two bytes per register, little-endian); a connect takes one byte (% 8 == 7 refuses it); and before
//   each poll a time step (1 byte, 0..255 ms).
// Checks (fail-safe reading, docs/safety.md "Safety I/O fails closed"): no crash or sanitizer report;
// a failed call, a wrong device id or an alive counter unchanged for longer than the stale timeout
// never yields a valid sample; a valid sample is never E-stop-free unless the chain input read closed;
// the poller's sample is valid only when the module's is, and carries the time taken before the read.
#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <string_view>

#include "ioct/drivers/io_module.h"
#include "ioct/firmware/controller_channels.h"
#include "ioct/firmware/safety_io_poller.h"
#include "ioct/hal/mock_clock.h"

namespace {

using ioct::hal::HalCode;
using ioct::hal::HalStatus;

// A Modbus peer whose answers are the fuzz input. Not thread-safe (one fuzz iteration).
class FuzzedPeer final : public ioct::hal::ModbusPort {
 public:
  FuzzedPeer(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  HalStatus Connect() override {
    if (Byte() % 8 == 7) return HalStatus(HalCode::kIo, "fuzzed connect refused");
    connected_ = true;
    return HalStatus::Ok();
  }
  void Close() override { connected_ = false; }
  bool connected() const override { return connected_; }
  HalStatus ReadDiscreteInputs(std::uint16_t, std::span<std::uint8_t> out) override {
    const HalStatus status = Outcome();
    if (!status.ok()) return status;
    for (std::uint8_t& bit : out) bit = Byte();
    last_chain_ = out.size() > ioct::drivers::io_map::kInputEstopChainClosed &&
                  out[ioct::drivers::io_map::kInputEstopChainClosed] != 0;
    return status;
  }
  HalStatus ReadCoils(std::uint16_t, std::span<std::uint8_t> out) override {
    const HalStatus status = Outcome();
    if (status.ok())
      for (std::uint8_t& bit : out) bit = Byte() & 1;
    return status;
  }
  HalStatus WriteCoil(std::uint16_t, bool) override { return Outcome(); }
  HalStatus ReadInputRegisters(std::uint16_t, std::span<std::uint16_t> out) override {
    const HalStatus status = Outcome();
    if (!status.ok()) return status;
    for (std::uint16_t& value : out) value = static_cast<std::uint16_t>(Byte() | (Byte() << 8));
    return status;
  }
  HalStatus ReadHoldingRegisters(std::uint16_t address, std::span<std::uint16_t> out) override {
    return ReadInputRegisters(address, out);
  }
  HalStatus WriteRegister(std::uint16_t, std::uint16_t) override { return Outcome(); }
  std::string_view Name() const override { return "fuzzed"; }

  bool exhausted() const { return at_ >= size_; }
  std::uint8_t Byte() { return at_ < size_ ? data_[at_++] : 0; }
  bool last_chain_closed() const { return last_chain_; }

 private:
  HalStatus Outcome() {
    if (!connected_) std::abort();  // our code must (re)connect before it calls
    const std::uint8_t outcome = Byte() % 8;
    if (outcome == 6) return HalStatus(HalCode::kTimeout, "fuzzed timeout");
    if (outcome == 7) {
      connected_ = false;  // as LibmodbusPort does on an I/O error
      return HalStatus(HalCode::kIo, "fuzzed I/O error");
    }
    return HalStatus::Ok();
  }

  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t at_ = 0;
  bool connected_ = false;
  bool last_chain_ = false;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedPeer peer(data, size);
  ioct::hal::MockClock clock;
  ioct::drivers::IoModuleOptions options;  // stale after 200 ms
  ioct::drivers::IoModule module(peer, clock, options);
  ioct::firmware::ControllerChannels channels;
  ioct::firmware::SafetyIoPoller poller(module, channels, clock);
  (void)module.Open();  // may fail; Poll reconnects
  std::uint16_t previous_counter = 0;
  bool have_counter = false;
  ioct::hal::TimePoint counter_changed{};
  for (int poll = 0; poll < 4096 && !peer.exhausted(); ++poll) {
    clock.Advance(std::chrono::milliseconds(peer.Byte()));
    const ioct::hal::TimePoint before = clock.Now();
    const ioct::firmware::SafetyInputs sample = poller.PollOnce();
    const ioct::drivers::IoModuleState& state = module.last();
    if (sample.sample_time != before) std::abort();  // stamped before the read
    if (sample.valid && !state.valid) std::abort();  // never more trusting than the module
    if (sample.valid && sample.estop_active != !state.estop_chain_closed) std::abort();
    if (!sample.valid && !sample.estop_active) std::abort();  // lost I/O reads as E-stop
    if (state.valid) {
      if (!peer.last_chain_closed() && state.estop_chain_closed) std::abort();
      // Our own model of the alive counter: a valid sample needs a change within the stale timeout.
      if (!have_counter || state.alive_counter != previous_counter) counter_changed = before;
      if (before - counter_changed > options.stale_timeout) std::abort();
    }
    if (state.valid || sample.valid) {
      have_counter = true;
      previous_counter = state.alive_counter;
    }
    ioct::firmware::SafetyInputs drained;
    while (channels.safety.TryPop(&drained)) {
    }
  }
  return 0;
}
