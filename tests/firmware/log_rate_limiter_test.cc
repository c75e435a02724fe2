#include "ioct/firmware/log_rate_limiter.h"

#include <doctest/doctest.h>

#include <stdexcept>

namespace {

using namespace ioct::firmware;
using std::chrono::milliseconds;

const TimePoint kStart = TimePoint{} + std::chrono::seconds(100);

}  // namespace

TEST_CASE("LogRateLimiter logs the first change at once and nothing while nothing changes") {
  LogRateLimiter limiter(milliseconds(1000));
  CHECK_FALSE(limiter.Update(kStart, false).log);
  const LogRateLimiter::Decision first = limiter.Update(kStart + milliseconds(10), true);
  CHECK(first.log);
  CHECK(first.not_logged == 0);
  for (int i = 1; i < 500; ++i) CHECK_FALSE(limiter.Update(kStart + milliseconds(10 + 10 * i), false).log);
  // A change long after the last line goes out at once, with nothing held back.
  const LogRateLimiter::Decision later = limiter.Update(kStart + milliseconds(6000), true);
  CHECK(later.log);
  CHECK(later.not_logged == 0);
}

TEST_CASE("LogRateLimiter holds back changes within the interval and counts them on the next line") {
  LogRateLimiter limiter(milliseconds(1000));
  REQUIRE(limiter.Update(kStart, true).log);
  for (int i = 1; i <= 9; ++i) CHECK_FALSE(limiter.Update(kStart + milliseconds(100 * i), true).log);
  const LogRateLimiter::Decision next = limiter.Update(kStart + milliseconds(1000), true);
  CHECK(next.log);
  CHECK(next.not_logged == 9);
  CHECK_FALSE(limiter.Update(kStart + milliseconds(1001), true).log);
}

TEST_CASE("LogRateLimiter writes the present state once the interval has passed after held-back changes") {
  LogRateLimiter limiter(milliseconds(1000));
  REQUIRE(limiter.Update(kStart, true).log);
  CHECK_FALSE(limiter.Update(kStart + milliseconds(200), true).log);
  CHECK_FALSE(limiter.Update(kStart + milliseconds(300), true).log);
  CHECK_FALSE(limiter.Update(kStart + milliseconds(999), false).log);
  const LogRateLimiter::Decision catch_up = limiter.Update(kStart + milliseconds(1000), false);
  CHECK(catch_up.log);
  CHECK(catch_up.not_logged == 2);
  // Only once: nothing is held back any more.
  CHECK_FALSE(limiter.Update(kStart + milliseconds(2500), false).log);
}

TEST_CASE("LogRateLimiter refuses an interval that is not positive") {
  CHECK_THROWS_AS(LogRateLimiter(milliseconds(0)), std::invalid_argument);
  CHECK_THROWS_AS(LogRateLimiter(milliseconds(-5)), std::invalid_argument);
  CHECK(LogRateLimiter(milliseconds(1)).interval() == milliseconds(1));
}
