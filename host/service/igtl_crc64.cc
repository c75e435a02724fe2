#include "ioct/host/service/igtl_crc64.h"

#include <array>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace ioct::host::service::igtl {
namespace {

constexpr std::uint64_t kPolynomial = 0x42F0E1EBA9EA3693ULL;  // P(x) = x^64 + this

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
    for (int b = 0; b < 256; ++b) tables[n][b] = (tables[n - 1][b] << 8) ^ tables[0][tables[n - 1][b] >> 56];
  return tables;
}

constexpr Tables kTables = MakeTables();

// Slice-by-8: about 1 GB/s here.
std::uint64_t Crc64Tables(const std::uint8_t* p, std::size_t left, std::uint64_t crc) {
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

#if defined(__x86_64__)
// x^n mod P, bit i = coefficient of x^i.
constexpr std::uint64_t XPowerModP(int n) {
  std::uint64_t r = 1;
  for (int k = 0; k < n; ++k) r = (r & (1ULL << 63)) ? (r << 1) ^ kPolynomial : r << 1;
  return r;
}

// Folding with carry-less multiplication (Intel, "Fast CRC Computation for Generic Polynomials Using
// PCLMULQDQ", 2009), in the natural bit order of this MSB-first CRC: 16 bytes loaded big-endian are a
// polynomial of degree < 128 (bit i = x^i). A block R = H x^64 + L followed by n more bits is worth
// R x^n = H x^(n+64) + L x^n, congruent mod P to clmul(H, x^(n+64) mod P) + clmul(L, x^n mod P), which
// fits in 128 bits again. Four lanes 64 bytes apart keep the multiplier busy; the lanes are folded
// together, and the last 128 bits and the tail go through the tables (which give R x^64 mod P).
#define IOCT_FOLDING_TARGET __attribute__((target("pclmul,ssse3")))

IOCT_FOLDING_TARGET inline __m128i LoadBigEndian(const std::uint8_t* at) {
  const __m128i reverse = _mm_set_epi8(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  return _mm_shuffle_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(at)), reverse);
}

// (x^(n+64) mod P) in the high half, (x^n mod P) in the low half.
IOCT_FOLDING_TARGET inline __m128i FoldConstants(int n) {
  return _mm_set_epi64x(static_cast<long long>(XPowerModP(n + 64)), static_cast<long long>(XPowerModP(n)));
}

IOCT_FOLDING_TARGET inline __m128i Fold(__m128i r, __m128i k) {
  return _mm_xor_si128(_mm_clmulepi64_si128(r, k, 0x11), _mm_clmulepi64_si128(r, k, 0x00));
}

IOCT_FOLDING_TARGET std::uint64_t Crc64Folding(const std::uint8_t* p, std::size_t left, std::uint64_t crc) {
  static const __m128i k512 = FoldConstants(512), k384 = FoldConstants(384), k256 = FoldConstants(256),
                       k128 = FoldConstants(128);
  // The register's value enters as an xor into the first 64 message bits.
  __m128i r0 = _mm_xor_si128(LoadBigEndian(p), _mm_set_epi64x(static_cast<long long>(crc), 0));
  __m128i r1 = LoadBigEndian(p + 16), r2 = LoadBigEndian(p + 32), r3 = LoadBigEndian(p + 48);
  p += 64;
  left -= 64;
  for (; left >= 64; p += 64, left -= 64) {
    r0 = _mm_xor_si128(Fold(r0, k512), LoadBigEndian(p));
    r1 = _mm_xor_si128(Fold(r1, k512), LoadBigEndian(p + 16));
    r2 = _mm_xor_si128(Fold(r2, k512), LoadBigEndian(p + 32));
    r3 = _mm_xor_si128(Fold(r3, k512), LoadBigEndian(p + 48));
  }
  __m128i r = _mm_xor_si128(_mm_xor_si128(Fold(r0, k384), Fold(r1, k256)), _mm_xor_si128(Fold(r2, k128), r3));
  for (; left >= 16; p += 16, left -= 16) r = _mm_xor_si128(Fold(r, k128), LoadBigEndian(p));
  alignas(16) std::uint8_t last[16];
  const __m128i reverse = _mm_set_epi8(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  _mm_store_si128(reinterpret_cast<__m128i*>(last), _mm_shuffle_epi8(r, reverse));
  return Crc64Tables(p, left, Crc64Tables(last, 16, 0));
}

bool HasFolding() {
  static const bool has = __builtin_cpu_supports("pclmul") && __builtin_cpu_supports("ssse3");
  return has;
}
#endif

}  // namespace

std::uint64_t Crc64(std::span<const std::uint8_t> bytes, std::uint64_t crc) {
#if defined(__x86_64__)
  if (bytes.size() >= 256 && HasFolding()) return Crc64Folding(bytes.data(), bytes.size(), crc);
#endif
  return Crc64Tables(bytes.data(), bytes.size(), crc);
}

std::uint64_t Crc64Portable(std::span<const std::uint8_t> bytes, std::uint64_t crc) {
  return Crc64Tables(bytes.data(), bytes.size(), crc);
}

}  // namespace ioct::host::service::igtl
