#pragma once
// Counts heap allocations made while an AllocationGuard is alive (global operator new is replaced
// in allocation_guard.cc for this test program). STYLE.md: the cyclic path is tested under a guard.
#include <cstddef>

namespace ioct::testing {

class AllocationGuard {
 public:
  AllocationGuard();
  ~AllocationGuard();
  AllocationGuard(const AllocationGuard&) = delete;
  AllocationGuard& operator=(const AllocationGuard&) = delete;
  /// Allocations since construction.
  std::size_t count() const;

 private:
  std::size_t start_;
};

}  // namespace ioct::testing
