#include "ioct/firmware/bus_load.h"

#include <string>

#include "ioct/proto/check.h"

namespace ioct::firmware {

int WorstCaseFrameBits(int data_bytes) {
  IOCT_CHECK(data_bytes >= 0 && data_bytes <= 8, "data_bytes = " + std::to_string(data_bytes));
  const int stuffed_region_bits = 34 + 8 * data_bytes;
  return 47 + 8 * data_bytes + (stuffed_region_bits - 1) / 4;
}

BusLoad ComputeBusLoad(const BusTraffic& traffic) {
  IOCT_CHECK(traffic.period.count() > 0 && traffic.bitrate_bit_per_s > 0 &&
                 traffic.drive_heartbeat_period.count() > 0 && traffic.joint_count >= 0,
             "period_us = " + std::to_string(traffic.period.count()) +
                 ", bitrate = " + std::to_string(traffic.bitrate_bit_per_s));
  BusLoad load;
  load.frames_per_cycle = 1 + 2 * traffic.joint_count;
  load.bits_per_cycle =
      WorstCaseFrameBits(0) +
      traffic.joint_count * (WorstCaseFrameBits(traffic.rpdo_bytes) + WorstCaseFrameBits(traffic.tpdo_bytes));
  const double cycles_per_s = 1e6 / static_cast<double>(traffic.period.count());
  load.heartbeat_bits_per_s = traffic.joint_count * WorstCaseFrameBits(1) * 1e3 /
                              static_cast<double>(traffic.drive_heartbeat_period.count());
  if (traffic.controller_heartbeat_period.count() > 0) {
    load.heartbeat_bits_per_s +=
        WorstCaseFrameBits(1) * 1e3 / static_cast<double>(traffic.controller_heartbeat_period.count());
  }
  load.bits_per_s = load.bits_per_cycle * cycles_per_s + load.heartbeat_bits_per_s;
  load.load = load.bits_per_s / static_cast<double>(traffic.bitrate_bit_per_s);
  return load;
}

}  // namespace ioct::firmware
