// The skip tally of tests/doctest_main.cc, checked by CTest (tests/CMakeLists.txt): run alone, the case
// that skips makes the program exit 77 (CTest: Skipped); with the case that asserts, it exits 0; and a
// case that fails after a skip still fails the program.
#include <doctest/doctest.h>

#include <cstdlib>

#include "test_skip.h"

TEST_CASE("skips") {
  ioct::test::Skip("this case only skips");
}

TEST_CASE("asserts") { CHECK(1 + 1 == 2); }

TEST_CASE("fails after a skip") {
  ioct::test::Skip("a skip does not hide a failure");
  CHECK(std::getenv("IOCT_SKIP_SELFTEST_NEVER_SET") != nullptr);
}
