#include "ioct/host/service/igtl_crc64.h"

#include <array>

namespace ioct::host::service::igtl {
namespace {

constexpr std::uint64_t kPolynomial = 0x42F0E1EBA9EA3693ULL;

// tables[0] is the classic byte table; tables[n][b] advances tables[n - 1][b] by one more zero byte.
using Tables = std::array<std::array<std::uint64_t, 256>, 8>;

constexpr Tables MakeTables() {
  Tables tables{};
  for (std::uint64_t b = 0; b < 256; ++b) {
    std::uint64_t crc = b << 56;
    for (int bit = 0; bit < 8; ++bit) crc = (crc & (1ULL << 63)) ? (crc << 1) ^ kPolynomial : crc << 1;
    tables[0][b] = crc;
  }
  for (int n = 1; n < 8; ++n)
    for (int b = 0; b < 256; ++b)
      tables[n][b] = (tables[n - 1][b] << 8) ^ tables[0][tables[n - 1][b] >> 56];
  return tables;
}

constexpr Tables kTables = MakeTables();

}  // namespace

std::uint64_t Crc64(std::span<const std::uint8_t> bytes, std::uint64_t crc) {
  const std::uint8_t* p = bytes.data();
  std::size_t left = bytes.size();
  while (left >= 8) {
    // The next 8 bytes as a big-endian word (the first byte is the most significant: MSB-first CRC).
    std::uint64_t word = 0;
    for (int n = 0; n < 8; ++n) word = (word << 8) | p[n];
    word ^= crc;
    crc = kTables[7][word >> 56] ^ kTables[6][(word >> 48) & 0xff] ^ kTables[5][(word >> 40) & 0xff] ^
          kTables[4][(word >> 32) & 0xff] ^ kTables[3][(word >> 24) & 0xff] ^
          kTables[2][(word >> 16) & 0xff] ^ kTables[1][(word >> 8) & 0xff] ^ kTables[0][word & 0xff];
    p += 8;
    left -= 8;
  }
  for (; left > 0; --left, ++p) crc = kTables[0][((crc >> 56) ^ *p) & 0xff] ^ (crc << 8);
  return crc;
}

}  // namespace ioct::host::service::igtl
