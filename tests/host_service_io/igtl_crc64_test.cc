#include "ioct/host/service/igtl_crc64.h"

#include <doctest/doctest.h>

#include <random>
#include <string>
#include <vector>

namespace ioct::host::service::igtl {
namespace {

// The definition, one bit at a time: CRC-64/ECMA-182, MSB first, init 0, no final xor.
std::uint64_t BitwiseCrc64(const std::vector<std::uint8_t>& bytes) {
  std::uint64_t crc = 0;
  for (std::uint8_t byte : bytes) {
    crc ^= static_cast<std::uint64_t>(byte) << 56;
    for (int bit = 0; bit < 8; ++bit)
      crc = (crc & (1ULL << 63)) ? (crc << 1) ^ 0x42F0E1EBA9EA3693ULL : crc << 1;
  }
  return crc;
}

TEST_CASE("Crc64 gives CRC-64/ECMA-182's check value for 123456789") {
  const std::string check = "123456789";
  CHECK(Crc64({reinterpret_cast<const std::uint8_t*>(check.data()), check.size()}) == 0x6C40DF5F0B497347ULL);
  CHECK(Crc64({}) == 0);
}

TEST_CASE("Crc64 agrees with the bitwise definition for random bytes of every length modulo 8, in pieces") {
  std::mt19937 random(15);
  for (std::size_t length : {1u, 7u, 8u, 9u, 63u, 64u, 1000u, 4099u}) {
    std::vector<std::uint8_t> bytes(length);
    for (auto& b : bytes) b = static_cast<std::uint8_t>(random());
    CAPTURE(length);
    const std::uint64_t whole = Crc64(bytes);
    CHECK(whole == BitwiseCrc64(bytes));
    const std::size_t cut = length / 3;
    CHECK(Crc64(std::span(bytes).subspan(cut), Crc64(std::span(bytes).first(cut))) == whole);
    bytes[length / 2] ^= 0x10;  // one flipped bit changes it
    CHECK(Crc64(bytes) != whole);
  }
}

TEST_CASE("Crc64's folding path equals the tables for every length around its block sizes, with any start") {
  std::mt19937_64 random(64);
  std::vector<std::uint8_t> bytes(70000);
  for (auto& b : bytes) b = static_cast<std::uint8_t>(random());
  for (std::size_t length = 250; length < 420; ++length) {
    CAPTURE(length);
    const std::uint64_t start = random();
    CHECK(Crc64(std::span(bytes).first(length), start) ==
          Crc64Portable(std::span(bytes).first(length), start));
  }
  CHECK(Crc64(bytes) == Crc64Portable(bytes));
  CHECK(Crc64(bytes) == BitwiseCrc64(bytes));
}

}  // namespace
}  // namespace ioct::host::service::igtl
