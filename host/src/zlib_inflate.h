#pragma once
// Internal to host/src: inflating deflate data of outside files (NRRD gzip payloads, .npz members) into a
// buffer that grows as decompressed bytes actually arrive, so a header that declares gigabytes for a
// few bytes of data allocates no more than those bytes produce. Not a public header.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace ioct::host {

/// Where InflateGrowing reads compressed bytes: fills `buffer` with up to `capacity` bytes and returns
/// how many it wrote (0 at the end of the input).
using CompressedSource = std::function<std::size_t(std::uint8_t* buffer, std::size_t capacity)>;

/// How InflateGrowing reads the stream.
struct InflateRequest {
  int window_bits = 15 + 32;         ///< as zlib's inflateInit2: -15 raw deflate, 15 + 32 zlib or gzip
  std::uint64_t skip_bytes = 0;      ///< decompressed bytes dropped before `expected_bytes` are kept
  std::uint64_t expected_bytes = 0;  ///< decompressed bytes wanted after the skip
  /// true: the stream must end exactly after skip_bytes + expected_bytes (a zip member); false: bytes
  /// after them are ignored (NRRD's reader stops at the volume's size).
  bool require_stream_end = false;
};

/// Inflates the stream from `source` into `out` (resized to exactly request.expected_bytes on
/// success). The buffer starts at 1 MiB at most and doubles as data arrive, never past expected_bytes.
/// Returns "" on success, otherwise why not: corrupt data (zlib's message), or the stream ended after
/// N of M bytes, or it holds more than M bytes (require_stream_end). `out` is unspecified on failure.
[[nodiscard]] std::string InflateGrowing(const CompressedSource& source, const InflateRequest& request,
                                         std::vector<std::uint8_t>* out);

}  // namespace ioct::host
