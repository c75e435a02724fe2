#include "allocation_guard.h"

#include <atomic>
#include <cstdlib>
#include <new>

namespace {
std::atomic<std::size_t> g_allocations{0};
std::atomic<int> g_armed{0};
}  // namespace

void* operator new(std::size_t size) {
  if (g_armed.load(std::memory_order_relaxed) > 0) g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* pointer = std::malloc(size == 0 ? 1 : size)) return pointer;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* pointer) noexcept { std::free(pointer); }
void operator delete[](void* pointer) noexcept { std::free(pointer); }
void operator delete(void* pointer, std::size_t) noexcept { std::free(pointer); }
void operator delete[](void* pointer, std::size_t) noexcept { std::free(pointer); }

namespace ioct::testing {

AllocationGuard::AllocationGuard() : start_(g_allocations.load()) { g_armed.fetch_add(1); }
AllocationGuard::~AllocationGuard() { g_armed.fetch_sub(1); }
std::size_t AllocationGuard::count() const { return g_allocations.load() - start_; }

}  // namespace ioct::testing
