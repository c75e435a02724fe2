#pragma once
// Internal to host/src: checked arithmetic for sizes and offsets read from outside bytes (file headers,
// zip directories, stream messages), and the limits every reader of such bytes applies before it
// allocates. One set of helpers for all parsers (nrrd_io, npz_reader, heidelberg_vol_reader,
// bscan_assembler). Not a public header.

#include <cstdint>
#include <initializer_list>
#include <optional>

namespace ioct::host {

/// Most bytes one decoded volume (or one decompressed member) may occupy: 4 GiB. Readers refuse a
/// header announcing more before allocating anything.
inline constexpr std::uint64_t kMaxVolumeBytes = std::uint64_t{4} << 30;

/// Largest expansion of deflate data: 1032:1 (zlib technical details, "Maximum compression factor";
/// a run of 258-byte matches coded in 2 bits each). A declared size above this times the compressed
/// bytes, plus kDeflateSlackBytes for the stream's headers and a final partial block, cannot be true.
inline constexpr std::uint64_t kMaxDeflateRatio = 1032;
inline constexpr std::uint64_t kDeflateSlackBytes = 64 * 1024;

/// a * b, or nullopt when the product does not fit in 64 bits.
[[nodiscard]] inline std::optional<std::uint64_t> CheckedMul(std::uint64_t a, std::uint64_t b) {
  std::uint64_t product = 0;
  if (__builtin_mul_overflow(a, b, &product)) return std::nullopt;
  return product;
}

/// a + b, or nullopt when the sum does not fit in 64 bits.
[[nodiscard]] inline std::optional<std::uint64_t> CheckedAdd(std::uint64_t a, std::uint64_t b) {
  std::uint64_t sum = 0;
  if (__builtin_add_overflow(a, b, &sum)) return std::nullopt;
  return sum;
}

/// The product of all `factors` (1 for none), or nullopt when it overflows 64 bits.
[[nodiscard]] inline std::optional<std::uint64_t> CheckedProduct(
    std::initializer_list<std::uint64_t> factors) {
  std::uint64_t product = 1;
  for (const std::uint64_t factor : factors) {
    const std::optional<std::uint64_t> next = CheckedMul(product, factor);
    if (!next) return std::nullopt;
    product = *next;
  }
  return product;
}

/// Whether the bytes [offset, offset + length) lie inside a buffer of `size` bytes, without the sum
/// wrapping around (offset and length straight from a file may be anything).
[[nodiscard]] inline bool RangeInside(std::uint64_t offset, std::uint64_t length, std::uint64_t size) {
  return offset <= size && length <= size - offset;
}

/// Most bytes `compressed_bytes` of deflate (raw, zlib or gzip) data can inflate to.
[[nodiscard]] inline std::uint64_t MaxInflatedBytes(std::uint64_t compressed_bytes) {
  const std::optional<std::uint64_t> most = CheckedMul(compressed_bytes, kMaxDeflateRatio);
  return most ? CheckedAdd(*most, kDeflateSlackBytes).value_or(UINT64_MAX) : UINT64_MAX;
}

}  // namespace ioct::host
