#include "ioct/host/allocator_tuning.h"

#include <doctest/doctest.h>
#include <sys/resource.h>

#include <cstring>
#include <memory>
#include <vector>

#include "sanitizer.h"
#include "test_skip.h"

namespace ioct::host {
namespace {

long MinorFaults() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_minflt;
}

// Eight buffers of ~4 MiB live at once, written, freed together (as a layer search's planes, ~32 MiB):
// with glibc's defaults the freed top of the heap exceeds its trim threshold and goes back to the kernel.
void EightPlanes(std::size_t extra_pages) {
  std::vector<std::unique_ptr<char[]>> planes;
  for (int k = 0; k < 8; ++k) {
    const std::size_t bytes = (std::size_t{4} << 20) + extra_pages * 4096;
    planes.emplace_back(new char[bytes]);
    std::memset(planes.back().get(), 1, bytes);
  }
}

TEST_CASE("TuneAllocatorForLargeBuffers keeps freed buffers of a few MiB for the next ones of another size, "
          "without a page fault per page") {
  if (test::kAddressSanitizer || test::kThreadSanitizer) {
    // The sanitizer's allocator replaces glibc's malloc, so mallopt(M_MMAP_THRESHOLD) has nothing to tune.
    test::Skip("built with a sanitizer whose allocator replaces glibc's malloc; mallopt does not apply");
    return;
  }
  const AllocatorTuning tuning = TuneAllocatorForLargeBuffers();
#if defined(__GLIBC__)
  REQUIRE_MESSAGE(tuning.applied, tuning.message);
  CHECK(tuning.mmap_threshold_bytes == 32u * 1024u * 1024u);
  EightPlanes(2);  // the heap grows once
  const long before = MinorFaults();
  for (std::size_t n = 0; n < 8; ++n) EightPlanes(n % 2);  // sizes vary by a page
  const long faults = MinorFaults() - before;
  // Measured: 65,312 faults with glibc's defaults (the 32 MiB given back and faulted in each time), 0 tuned.
  CHECK_MESSAGE(faults < 2000, "minor page faults over 8 rounds of 8 x 4 MiB: ", faults);
#else
  CHECK_FALSE(tuning.applied);
  CHECK_FALSE(tuning.message.empty());
#endif
}

}  // namespace
}  // namespace ioct::host
