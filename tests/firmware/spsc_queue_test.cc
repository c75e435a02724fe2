#include "ioct/firmware/spsc_queue.h"

#include <doctest/doctest.h>

#include <cstdint>
#include <thread>

using ioct::firmware::SpscQueue;

TEST_CASE("SpscQueue holds capacity minus one elements in FIFO order") {
  SpscQueue<int, 8> queue;
  CHECK(queue.capacity() == 7);
  for (int i = 0; i < 7; ++i) CHECK(queue.TryPush(i));
  CHECK_FALSE(queue.TryPush(99));
  int value = -1;
  for (int i = 0; i < 7; ++i) {
    REQUIRE(queue.TryPop(&value));
    CHECK(value == i);
  }
  CHECK_FALSE(queue.TryPop(&value));
  CHECK(queue.Front() == nullptr);
}

TEST_CASE("SpscQueue Front and Pop read in place") {
  SpscQueue<int, 4> queue;
  CHECK(queue.TryPush(5));
  REQUIRE(queue.Front() != nullptr);
  CHECK(*queue.Front() == 5);
  queue.Pop();
  CHECK(queue.Front() == nullptr);
}

TEST_CASE("SpscQueue passes a million values between two threads without loss or reordering") {
  struct Item {
    std::uint64_t sequence;
    std::uint64_t check;
  };
  SpscQueue<Item, 64> queue;
  constexpr std::uint64_t kCount = 1'000'000;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kCount;) {
      if (queue.TryPush(Item{i, i * 2654435761u})) ++i;
    }
  });
  std::uint64_t expected = 0;
  bool ordered = true;
  Item item{};
  while (expected < kCount) {
    if (!queue.TryPop(&item)) continue;
    ordered = ordered && item.sequence == expected && item.check == expected * 2654435761u;
    ++expected;
  }
  producer.join();
  CHECK(ordered);
  CHECK(expected == kCount);
}
