// Skipping a test case with its reason, so that CTest shows "Skipped" instead of a silent pass.
#pragma once

#include <filesystem>
#include <initializer_list>
#include <string>

namespace ioct::test {

/// Marks the running test case skipped: prints "SKIPPED: <test case>: <reason>" to stdout. The
/// caller returns from the test case right after. The doctest main (tests/doctest_main.cc) then exits
/// with 77, which every ioct_doctest test registers as CTest's SKIP_RETURN_CODE, when every test case
/// it ran was skipped and none failed; a run of several test cases that skipped only some exits 0.
/// Not thread safe: call it from the test case's thread.
void Skip(const std::string& reason);

/// Returns true when every path in `paths` exists; otherwise skips the running test case (Skip) naming
/// the first missing path and `what` it would have held, and returns false. Use:
/// `if (!test::PresentOrSkip({path}, "the real needle volumes")) return;`
[[nodiscard]] bool PresentOrSkip(std::initializer_list<std::filesystem::path> paths, const std::string& what);

/// The folder of the real recordings (CMake cache variable IOCT_DATA_DIR, by default ../shared/data
/// beside the source tree). Its files may be absent: guard each use with PresentOrSkip.
std::filesystem::path DataDir();

}  // namespace ioct::test
