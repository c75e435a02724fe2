#pragma once
/// @file Always-on internal invariant checks (STYLE.md, Errors): a broken invariant is our bug, so it
/// aborts with file, line, the condition and a message with the values. Never for bad input.
/// Lives in proto/ because it is the one layer every part (host, firmware, hal, drivers) may include.

#include <cstdio>
#include <cstdlib>
#include <string>

namespace ioct {

[[noreturn]] inline void CheckFailed(const char* file, int line, const char* condition,
                                     const std::string& message) {
  std::fprintf(stderr, "%s:%d: internal check failed: %s: %s\n", file, line, condition, message.c_str());
  std::fflush(stderr);
  std::abort();
}

}  // namespace ioct

/// IOCT_CHECK(condition, message): aborts with file, line and `message` (a std::string expression,
/// evaluated only on failure) when `condition` is false.
#define IOCT_CHECK(condition, message)                                  \
  do {                                                                  \
    if (!(condition)) [[unlikely]] {                                    \
      ::ioct::CheckFailed(__FILE__, __LINE__, #condition, (message));   \
    }                                                                   \
  } while (false)
