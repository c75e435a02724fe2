// libFuzzer target for CANopen frames from the bus (issue 14): whatever arrives on the CAN bus reaches
// the controller's drive model (Cia402Drive::OnFrame / Update: NMT, heartbeat, EMCY, TPDO decoding), the
// EMCY decoder, and the drive simulator (SimulatedDrive::OnFrame / Step: its SDO server, NMT, SYNC,
// RPDOs, the supervision of its master). The input is a sequence of records
//   id (2 bytes, little-endian, 11 bits kept), flags (1 byte: bit 0 remote, bits 4..7 dlc % 9),
//   dlc data bytes, time step (1 byte, 0..255 ms)
// Checks: no crash or sanitizer report; every frame the simulator sends is a valid frame; a decoded EMCY
// re-encodes to a frame that decodes to the same message.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "ioct/drivers/cia402_drive.h"
#include "ioct/drivers/emcy.h"
#include "simulated_drive.h"

namespace {

using ioct::hal::CanFrame;

void CheckEmcyRoundTrip(const CanFrame& frame) {
  const auto message = ioct::drivers::DecodeEmcy(frame);
  if (!message) return;
  const auto again = ioct::drivers::DecodeEmcy(ioct::drivers::MakeEmcyFrame(*message));
  if (!again || again->node_id != message->node_id || again->error_code != message->error_code ||
      again->error_register != message->error_register || again->manufacturer != message->manufacturer) {
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ioct::drivers::Cia402DriveConfig config;  // node 1, defaults valid
  config.master_node_id = 127;              // as the controller configures it
  ioct::drivers::Cia402Drive drive(config);
  ioct::tools::SimulatedDriveOptions options;  // node 1
  ioct::tools::SimulatedDrive simulated(options, [](const CanFrame& out) {
    if (!out.Valid()) std::abort();
  });
  ioct::hal::TimePoint now{std::chrono::seconds(1)};
  drive.StartSupervision(now);
  simulated.Boot(now);
  std::size_t at = 0;
  while (at + 3 <= size) {
    CanFrame frame;
    frame.id = (static_cast<std::uint32_t>(data[at]) | (static_cast<std::uint32_t>(data[at + 1]) << 8)) &
               CanFrame::kMaxStandardId;
    frame.remote = (data[at + 2] & 0x01) != 0;
    frame.dlc = static_cast<std::uint8_t>((data[at + 2] >> 4) % 9);
    at += 3;
    for (std::uint8_t i = 0; i < frame.dlc && at < size; ++i) frame.data[i] = data[at++];
    frame.timestamp = now;
    (void)drive.OnFrame(frame);
    simulated.OnFrame(frame, now);
    CheckEmcyRoundTrip(frame);
    if (at < size) now += std::chrono::milliseconds(data[at++]);
    drive.Update(now);
    simulated.Step(now);
  }
  return 0;
}
