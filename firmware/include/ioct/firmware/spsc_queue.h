#pragma once
/// @file SpscQueue: a lock-free single-producer / single-consumer ring buffer of fixed capacity, the only
/// channel between the controller's real-time thread and its communication thread (no locks shared,
/// no heap allocation after construction, wait-free push and pop).
///
/// Memory ordering (the classic Lamport queue with C++11 atomics): the producer writes the slot, then
/// publishes the new tail with release; the consumer reads the tail with acquire, reads the slot, then
/// frees it by publishing the new head with release. Each index is written by one thread only.

#include <array>
#include <atomic>
#include <cstddef>
#include <new>
#include <type_traits>

namespace ioct::firmware {

/// Thread safety: exactly one thread calls TryPush, exactly one (other) thread calls TryPop / Front.
/// `Capacity` must be a power of two; one slot stays empty, so Capacity - 1 elements fit.
template <typename T, std::size_t Capacity>
class SpscQueue {
  static_assert(Capacity >= 2 && (Capacity & (Capacity - 1)) == 0, "Capacity must be a power of two >= 2");
  static_assert(std::is_copy_assignable_v<T>, "elements are copied in and out");

 public:
  SpscQueue() = default;
  SpscQueue(const SpscQueue&) = delete;
  SpscQueue& operator=(const SpscQueue&) = delete;

  /// Largest number of queued elements.
  static constexpr std::size_t capacity() { return Capacity - 1; }

  /// Producer: copies `value` in. False (nothing changed) when the queue is full.
  bool TryPush(const T& value) {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    const std::size_t next = (tail + 1) & (Capacity - 1);
    if (next == head_.load(std::memory_order_acquire)) return false;
    slots_[tail] = value;
    tail_.store(next, std::memory_order_release);
    return true;
  }

  /// Consumer: copies the oldest element into `*out` and removes it. False when empty.
  bool TryPop(T* out) {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    if (head == tail_.load(std::memory_order_acquire)) return false;
    *out = slots_[head];
    head_.store((head + 1) & (Capacity - 1), std::memory_order_release);
    return true;
  }

  /// Consumer: the oldest element without removing it, or nullptr when empty. Valid until Pop().
  const T* Front() const {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    if (head == tail_.load(std::memory_order_acquire)) return nullptr;
    return &slots_[head];
  }

  /// Consumer: removes the oldest element. Precondition: Front() != nullptr.
  void Pop() {
    head_.store((head_.load(std::memory_order_relaxed) + 1) & (Capacity - 1), std::memory_order_release);
  }

  /// Approximate number of elements (exact when called by either side while the other is idle).
  std::size_t size_approx() const {
    return (tail_.load(std::memory_order_acquire) - head_.load(std::memory_order_acquire)) & (Capacity - 1);
  }

 private:
  // Head and tail on their own cache lines so the two threads do not false-share.
  static constexpr std::size_t kCacheLine = 64;
  alignas(kCacheLine) std::atomic<std::size_t> head_{0};
  alignas(kCacheLine) std::atomic<std::size_t> tail_{0};
  alignas(kCacheLine) std::array<T, Capacity> slots_{};
};

}  // namespace ioct::firmware
