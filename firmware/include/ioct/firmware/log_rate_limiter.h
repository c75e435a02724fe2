#pragma once
/// @file LogRateLimiter: decides which lines of a stream of state changes (a safety I/O module that
/// flaps between answering and lost, a contact that bounces) reach the log, so that a flapping input
/// cannot flood it: the first change at once, then at most one line per interval with the number of
/// changes not logged since the previous line; and once the interval has passed after such suppressed
/// changes, one more line even without a new change, so that the log's last line always tells the
/// present state within one interval and one call.

#include <chrono>
#include <cstdint>

#include "ioct/firmware/motion_types.h"

namespace ioct::firmware {

/// Thread safety: one thread (the one that logs); no heap, no blocking.
class LogRateLimiter {
 public:
  /// What to do after one call of Update().
  struct Decision {
    bool log = false;              ///< write a line describing the current state now
    std::uint64_t not_logged = 0;  ///< with log: changes between the previous line and this one that got
                                   ///< no line of their own
  };

  /// `interval`: the shortest time between two lines, > 0. Throws std::invalid_argument naming the value.
  explicit LogRateLimiter(std::chrono::milliseconds interval);

  /// Call on every observation at `now` (monotonic, not decreasing); `changed`: the state differs from
  /// the previous observation's.
  Decision Update(TimePoint now, bool changed);

  std::chrono::milliseconds interval() const { return interval_; }

 private:
  std::chrono::milliseconds interval_;
  bool has_logged_ = false;
  TimePoint last_line_{};
  std::uint64_t not_logged_ = 0;
};

}  // namespace ioct::firmware
