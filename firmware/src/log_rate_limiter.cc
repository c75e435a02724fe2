#include "ioct/firmware/log_rate_limiter.h"

#include <stdexcept>
#include <string>

namespace ioct::firmware {

LogRateLimiter::LogRateLimiter(std::chrono::milliseconds interval) : interval_(interval) {
  if (interval <= std::chrono::milliseconds(0)) {
    throw std::invalid_argument("LogRateLimiter: interval = " + std::to_string(interval.count()) +
                                " ms; accepted > 0 ms");
  }
}

LogRateLimiter::Decision LogRateLimiter::Update(TimePoint now, bool changed) {
  if (!changed && not_logged_ == 0) return {};
  const bool due = !has_logged_ || now - last_line_ >= interval_;
  if (!due) {
    if (changed) ++not_logged_;
    return {};
  }
  // A new change, or the catch-up line for changes held back: either way the current state goes out.
  const Decision decision{.log = true, .not_logged = not_logged_};
  has_logged_ = true;
  last_line_ = now;
  not_logged_ = 0;
  return decision;
}

}  // namespace ioct::firmware
