#pragma once
// A cap on single heap allocations for the readers' tests (global operator new is replaced in
// allocation_cap.cc for the ioct_host_io_tests program): while an AllocationCap is alive, a request
// above its limit, from any thread, throws std::bad_alloc instead of allocating, and is counted. A test
// can so show that a tiny malformed file does not make a reader allocate gigabytes, without doing it.
#include <cstddef>

namespace ioct::testing {

class AllocationCap {
 public:
  /// Refuses every single allocation above `max_bytes` until destroyed. Caps do not nest.
  explicit AllocationCap(std::size_t max_bytes);
  ~AllocationCap();
  AllocationCap(const AllocationCap&) = delete;
  AllocationCap& operator=(const AllocationCap&) = delete;
  /// Requests refused since construction.
  std::size_t refused() const;
  /// The largest request seen since construction, refused or not, in bytes.
  std::size_t largest_bytes() const;
};

}  // namespace ioct::testing
