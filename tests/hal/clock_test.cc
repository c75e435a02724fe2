#include "ioct/hal/clock.h"

#include <doctest/doctest.h>

#include <chrono>
#include <thread>

#include "ioct/hal/mock_clock.h"
#include "ioct/hal/simulated_clock.h"

using namespace ioct::hal;
using namespace std::chrono_literals;

TEST_CASE("PosixClock is the monotonic clock of std::chrono::steady_clock") {
  PosixClock clock;
  const auto a = std::chrono::steady_clock::now();
  const auto b = clock.Now();
  const auto c = std::chrono::steady_clock::now();
  CHECK(a <= b);
  CHECK(b <= c);
}

TEST_CASE("PosixClock sleeps until an absolute deadline, not less") {
  PosixClock clock;
  for (int i = 0; i < 20; ++i) {
    const TimePoint deadline = clock.Now() + 2ms;
    clock.SleepUntil(deadline);
    const TimePoint woke = clock.Now();
    CHECK(woke >= deadline);
    CHECK(woke - deadline < 50ms);  // generous: a loaded 2-core VM
  }
  const TimePoint before = clock.Now();
  clock.SleepUntil(before - 1s);  // a past deadline returns at once
  CHECK(clock.Now() - before < 10ms);
}

TEST_CASE("A periodic loop on absolute deadlines does not drift") {
  PosixClock clock;
  const TimePoint start = clock.Now();
  TimePoint deadline = start;
  for (int i = 0; i < 50; ++i) {
    deadline += 1ms;
    clock.SleepUntil(deadline);
  }
  const auto elapsed = clock.Now() - start;
  CHECK(elapsed >= 50ms);
  CHECK(elapsed < 80ms);
}

TEST_CASE("SimulatedClock moves only forward and only when told") {
  SimulatedClock clock;
  const TimePoint start = clock.Now();
  std::this_thread::sleep_for(1ms);
  CHECK(clock.Now() == start);
  clock.Advance(5ms);
  CHECK(clock.Now() == start + 5ms);
  clock.SleepUntil(start + 20ms);
  CHECK(clock.Now() == start + 20ms);
  clock.SleepUntil(start);  // never backward
  CHECK(clock.Now() == start + 20ms);
}

TEST_CASE("MockClock records each deadline it was asked to sleep until") {
  MockClock clock;
  const TimePoint start = clock.Now();
  clock.SleepUntil(start + 1ms);
  clock.SleepUntil(start + 3ms);
  REQUIRE(clock.deadlines().size() == 2);
  CHECK(clock.deadlines()[1] == start + 3ms);
  CHECK(clock.Now() == start + 3ms);
}
