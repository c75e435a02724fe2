// Which sanitizer this test program is built with (IOCT_SANITIZE), so that a test case that cannot
// pass under it for a reason other than a bug skips with that reason (test_skip.h) instead of failing.
#pragma once

namespace ioct::test {

#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define IOCT_TEST_ASAN 1
#endif
#if __has_feature(thread_sanitizer)
#define IOCT_TEST_TSAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define IOCT_TEST_ASAN 1
#endif
#if defined(__SANITIZE_THREAD__)
#define IOCT_TEST_TSAN 1
#endif

/// True in a program built with AddressSanitizer (GCC: __SANITIZE_ADDRESS__, clang: __has_feature).
#if defined(IOCT_TEST_ASAN)
inline constexpr bool kAddressSanitizer = true;
#else
inline constexpr bool kAddressSanitizer = false;
#endif

/// True in a program built with ThreadSanitizer.
#if defined(IOCT_TEST_TSAN)
inline constexpr bool kThreadSanitizer = true;
#else
inline constexpr bool kThreadSanitizer = false;
#endif

}  // namespace ioct::test
