#pragma once
/// @file CAN bus-load arithmetic of the controller's cycle (docs/controller.md, "Cycle period and bus
/// load"). Worst-case classic CAN 2.0A frame length (ISO 11898-1, 11-bit identifier):
///   bits(n data bytes) = 47 fixed bits (SOF, id, RTR, IDE, r0, DLC, CRC, CRC and ACK delimiters,
///                        ACK slot, EOF, 3-bit intermission)
///                      + 8 n data bits
///                      + floor((34 + 8 n - 1) / 4) worst-case stuff bits (the 34 + 8 n bits from SOF
///                        to the end of the CRC are stuffed; one stuff bit can follow every 4 bits when
///                        the stuff bit starts the next run).
/// So a 0-byte SYNC is 55 bits, a 6-byte PDO 115 bits, an 8-byte frame 135 bits.
/// Per cycle the controller puts 1 SYNC + one RPDO1 (controlword + target, 6 bytes) and receives one
/// TPDO1 (statusword + position actual, 6 bytes) per joint on the bus; each drive adds one 1-byte
/// heartbeat per heartbeat period, and the controller one per controller heartbeat period. Three joints
/// at 1 kHz, 1 Mbit/s: (55 + 6 * 115) bits * 1000 / s = 74.5 % -> refused; at 500 Hz 37.3 %.

#include <chrono>
#include <cstdint>

namespace ioct::firmware {

/// Largest accepted bus load (fraction of the bit rate), as DESIGN.md asks.
inline constexpr double kMaxBusLoad = 0.70;

/// Worst-case length in bits of a classic CAN frame with an 11-bit id and `data_bytes` (0..8) bytes,
/// bit stuffing included. Precondition: data_bytes <= 8 (checked).
int WorstCaseFrameBits(int data_bytes);

/// The traffic of one configuration.
struct BusTraffic {
  int joint_count = 3;
  std::chrono::microseconds period{2000};
  std::uint32_t bitrate_bit_per_s = 1'000'000;
  int rpdo_bytes = 6;  ///< RPDO1: controlword 0x6040 (2) + target position 0x607A (4)
  int tpdo_bytes = 6;  ///< TPDO1: statusword 0x6041 (2) + position actual 0x6064 (4)
  std::chrono::milliseconds drive_heartbeat_period{50};
  /// The controller's own 1-byte heartbeat, which the drives supervise; 0 = none.
  std::chrono::milliseconds controller_heartbeat_period{0};
};

/// The arithmetic, for logs and docs.
struct BusLoad {
  int frames_per_cycle = 0;  ///< SYNC + RPDO and TPDO per joint
  int bits_per_cycle = 0;    ///< worst case, stuffing included
  double heartbeat_bits_per_s = 0.0;  ///< the drives' and the controller's heartbeats
  double bits_per_s = 0.0;  ///< cyclic traffic plus heartbeats
  double load = 0.0;        ///< bits_per_s / bit rate
};

/// Computes the worst-case load. Precondition: positive period, bit rate and heartbeat period (checked).
BusLoad ComputeBusLoad(const BusTraffic& traffic);

}  // namespace ioct::firmware
