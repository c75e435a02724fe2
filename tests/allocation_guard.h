#pragma once
// The test programs' one replacement of the global operator new/delete (allocation_guard.cc, linked
// into the programs that use these classes): an AllocationGuard counts the heap allocations made while
// it is alive (STYLE.md: the cyclic path is tested under a guard that fails on any allocation), an
// AllocationCap refuses single allocations above a limit (a tiny malformed file must not make a reader
// allocate gigabytes). Both see allocations from every thread; operator new, new[] and their nothrow
// forms all count.
#include <cstddef>

namespace ioct::testing {

/// Counts allocations from construction on. Guards may nest; each counts every allocation made while
/// it is alive.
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

/// Refuses every single allocation above `max_bytes` (std::bad_alloc, or nullptr from the nothrow
/// forms) until destroyed. Caps do not nest.
class AllocationCap {
 public:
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
