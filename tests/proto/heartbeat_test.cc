#include "ioct/proto/heartbeat.h"

#include <doctest/doctest.h>

#include "ioct/v1/motion.pb.h"

namespace ioct::proto {

using std::chrono::microseconds;
using std::chrono::milliseconds;

TEST_CASE("HeartbeatSender is due once per period with increasing counters and no drift") {
  HeartbeatSender sender(milliseconds(100));
  const SteadyTime t0{};
  ioct::v1::Heartbeat hb;
  REQUIRE(sender.Due(t0 + milliseconds(1), &hb));
  CHECK(hb.counter() == 1);
  CHECK_FALSE(sender.Due(t0 + milliseconds(50), &hb));
  REQUIRE(sender.Due(t0 + milliseconds(105), &hb));
  CHECK(hb.counter() == 2);
  // Next is due at 201 ms (from the schedule), not 205 ms (from when it was sent).
  CHECK(sender.Due(t0 + milliseconds(202), &hb));
  CHECK(hb.counter() == 3);
}

TEST_CASE("HeartbeatWatchdog expires only after the timeout without a heartbeat") {
  HeartbeatWatchdog watchdog(milliseconds(200));
  const SteadyTime t0{};
  CHECK_FALSE(watchdog.Expired(t0 + milliseconds(1000)));  // not armed
  watchdog.Arm(t0);
  CHECK_FALSE(watchdog.Expired(t0 + milliseconds(200)));
  CHECK(watchdog.Expired(t0 + milliseconds(201)));
  watchdog.Feed(t0 + milliseconds(300));
  CHECK_FALSE(watchdog.Expired(t0 + milliseconds(450)));
  CHECK(watchdog.Expired(t0 + milliseconds(501)));
}

}  // namespace ioct::proto
