#pragma once
// A UDP port for one test run: distinct across processes running at the same time (ctest -j, other
// engineers' tests), so simulated buses of different tests never share a multicast group:port.
#include <unistd.h>

#include <cstdint>
#include <random>

namespace ioct::testing {

inline std::uint16_t UniquePort() {
  static std::mt19937 random(static_cast<unsigned>(::getpid()) * 2654435761u);
  return static_cast<std::uint16_t>(30000 + random() % 20000);
}

}  // namespace ioct::testing
