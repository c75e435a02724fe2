#pragma once
// Internal to host/src (nrrd_io.cc): the gzip payload of NRRD files, streamed through zlib in 1 MiB
// chunks. Not a public header.

#include <cstdint>
#include <cstdio>
#include <span>
#include <string>
#include <vector>

#include "ioct/host/nrrd_io.h"

namespace ioct::host::nrrd_detail {

/// Writes `data` gzip-compressed (zlib windowBits 15 + 16) at `level` to `file`. kIo on failure.
FileStatus WriteGzip(std::FILE* file, std::span<const std::uint8_t> data, int level, const std::string& path);

/// Inflates a gzip or zlib stream from `file`, skipping the first `byte_skip` decompressed bytes, into
/// exactly `expected_bytes` bytes in `out`, which grows as data arrive (zlib_inflate.h). The caller
/// checks `expected_bytes` against what the file's remaining bytes can hold (checked_size.h) first.
/// kFormat when the data are corrupt or end early.
FileStatus Inflate(std::FILE* file, std::uint64_t expected_bytes, long long byte_skip,
                   std::vector<std::uint8_t>* out, const std::string& path);

}  // namespace ioct::host::nrrd_detail
