#include "allocation_guard.h"

#include <atomic>
#include <cstdlib>
#include <new>

namespace {

constexpr std::size_t kNoCap = static_cast<std::size_t>(-1);
std::atomic<std::size_t> g_allocations{0};  // counted while a guard is alive
std::atomic<int> g_guards{0};
std::atomic<std::size_t> g_cap_bytes{kNoCap};
std::atomic<std::size_t> g_refused{0};
std::atomic<std::size_t> g_largest_bytes{0};

// malloc's memory for `size` bytes, or nullptr when a cap refuses it or malloc has none.
void* Allocate(std::size_t size) noexcept {
  if (g_guards.load(std::memory_order_relaxed) > 0) g_allocations.fetch_add(1, std::memory_order_relaxed);
  const std::size_t cap = g_cap_bytes.load(std::memory_order_relaxed);
  if (cap != kNoCap) {
    std::size_t largest = g_largest_bytes.load(std::memory_order_relaxed);
    while (size > largest && !g_largest_bytes.compare_exchange_weak(largest, size)) {
    }
    if (size > cap) {
      g_refused.fetch_add(1, std::memory_order_relaxed);
      return nullptr;
    }
  }
  return std::malloc(size == 0 ? 1 : size);
}

void* AllocateOrThrow(std::size_t size) {
  if (void* pointer = Allocate(size)) return pointer;
  throw std::bad_alloc();
}

}  // namespace

void* operator new(std::size_t size) { return AllocateOrThrow(size); }
void* operator new[](std::size_t size) { return AllocateOrThrow(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept { return Allocate(size); }
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept { return Allocate(size); }
void operator delete(void* pointer) noexcept { std::free(pointer); }
void operator delete[](void* pointer) noexcept { std::free(pointer); }
void operator delete(void* pointer, std::size_t) noexcept { std::free(pointer); }
void operator delete[](void* pointer, std::size_t) noexcept { std::free(pointer); }
void operator delete(void* pointer, const std::nothrow_t&) noexcept { std::free(pointer); }
void operator delete[](void* pointer, const std::nothrow_t&) noexcept { std::free(pointer); }

namespace ioct::testing {

AllocationGuard::AllocationGuard() : start_(g_allocations.load()) { g_guards.fetch_add(1); }
AllocationGuard::~AllocationGuard() { g_guards.fetch_sub(1); }
std::size_t AllocationGuard::count() const { return g_allocations.load() - start_; }

AllocationCap::AllocationCap(std::size_t max_bytes) {
  g_refused.store(0);
  g_largest_bytes.store(0);
  g_cap_bytes.store(max_bytes);
}
AllocationCap::~AllocationCap() { g_cap_bytes.store(kNoCap); }
std::size_t AllocationCap::refused() const { return g_refused.load(); }
std::size_t AllocationCap::largest_bytes() const { return g_largest_bytes.load(); }

}  // namespace ioct::testing
