#include "ioct/firmware/bus_load.h"

#include <doctest/doctest.h>

using namespace ioct::firmware;

TEST_CASE("WorstCaseFrameBits gives the stuffed lengths of classic 11-bit frames") {
  CHECK(WorstCaseFrameBits(0) == 55);   // SYNC
  CHECK(WorstCaseFrameBits(1) == 65);   // heartbeat
  CHECK(WorstCaseFrameBits(6) == 115);  // RPDO1 / TPDO1
  CHECK(WorstCaseFrameBits(8) == 135);  // the ~135 bits of an 8-byte frame
}

TEST_CASE("Three joints at 1 kHz on 1 Mbit/s load the bus about 75 percent and 500 Hz about 38 percent") {
  BusTraffic traffic;
  traffic.joint_count = 3;
  traffic.period = std::chrono::microseconds(1000);
  const BusLoad fast = ComputeBusLoad(traffic);
  CHECK(fast.frames_per_cycle == 7);
  CHECK(fast.bits_per_cycle == 55 + 6 * 115);
  CHECK(fast.load == doctest::Approx(0.745 + 3 * 65 * 20 / 1e6));
  CHECK(fast.load > kMaxBusLoad);
  traffic.period = std::chrono::microseconds(2000);
  const BusLoad slow = ComputeBusLoad(traffic);
  CHECK(slow.load == doctest::Approx(0.3725 + 0.0039));
  CHECK(slow.load < kMaxBusLoad);
}

TEST_CASE("Five joints need at most 500 Hz to stay under 70 percent") {
  BusTraffic traffic;
  traffic.joint_count = 5;
  traffic.period = std::chrono::microseconds(1000);
  CHECK(ComputeBusLoad(traffic).load > kMaxBusLoad);
  traffic.period = std::chrono::microseconds(2000);
  CHECK(ComputeBusLoad(traffic).load < kMaxBusLoad);
}

TEST_CASE("Halving the bit rate doubles the load") {
  BusTraffic traffic;
  const double at_1m = ComputeBusLoad(traffic).load;
  traffic.bitrate_bit_per_s = 500'000;
  CHECK(ComputeBusLoad(traffic).load == doctest::Approx(2.0 * at_1m));
}

TEST_CASE("The controller's own heartbeat adds one 65-bit frame per heartbeat period") {
  BusTraffic traffic;
  const double without = ComputeBusLoad(traffic).load;
  traffic.controller_heartbeat_period = std::chrono::milliseconds(20);
  const BusLoad with = ComputeBusLoad(traffic);
  CHECK(with.load == doctest::Approx(without + 65 * 50 / 1e6));
  CHECK(with.frames_per_cycle == 7);  // not a per-cycle frame
}
