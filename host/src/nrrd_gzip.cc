#include "nrrd_gzip.h"

#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <vector>

#include "zlib_inflate.h"

namespace ioct::host::nrrd_detail {
namespace {

constexpr std::size_t kChunkBytes = 1u << 20;

FileStatus WriteAll(std::FILE* file, const void* data, std::size_t size, const std::string& path) {
  if (size > 0 && std::fwrite(data, 1, size, file) != size) {
    return {FileCode::kIo, path + ": write failed: " + std::strerror(errno)};
  }
  return {};
}

FileStatus Format(const std::string& path, const std::string& what) {
  return {FileCode::kFormat, path + ": " + what};
}

}  // namespace

FileStatus WriteGzip(std::FILE* file, std::span<const std::uint8_t> data, int level,
                     const std::string& path) {
  z_stream stream{};
  // windowBits 15 + 16: gzip wrapper, as NRRD's "encoding: gzip" requires.
  if (deflateInit2(&stream, level, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK) {
    return {FileCode::kIo, path + ": deflateInit2 failed"};
  }
  std::vector<std::uint8_t> out(kChunkBytes);
  std::size_t offset = 0;
  FileStatus status;
  int flush = Z_NO_FLUSH;
  do {
    const std::size_t take = std::min<std::size_t>(kChunkBytes, data.size() - offset);
    stream.next_in = const_cast<Bytef*>(data.data() + offset);
    stream.avail_in = static_cast<uInt>(take);
    offset += take;
    flush = offset == data.size() ? Z_FINISH : Z_NO_FLUSH;
    do {
      stream.next_out = out.data();
      stream.avail_out = static_cast<uInt>(out.size());
      deflate(&stream, flush);
      status = WriteAll(file, out.data(), out.size() - stream.avail_out, path);
      if (!status.ok()) break;
    } while (stream.avail_out == 0);
  } while (status.ok() && flush != Z_FINISH);
  deflateEnd(&stream);
  return status;
}

FileStatus Inflate(std::FILE* file, std::uint64_t expected_bytes, long long byte_skip,
                   std::vector<std::uint8_t>* out, const std::string& path) {
  const CompressedSource source = [file](std::uint8_t* buffer, std::size_t capacity) {
    return std::fread(buffer, 1, capacity, file);
  };
  const InflateRequest request{.window_bits = 15 + 32,  // zlib or gzip header, detected
                               .skip_bytes = static_cast<std::uint64_t>(std::max<long long>(byte_skip, 0)),
                               .expected_bytes = expected_bytes,
                               .require_stream_end = false};
  if (const std::string problem = InflateGrowing(source, request, out); !problem.empty()) {
    return Format(path, "gzip data: " + problem);
  }
  return {};
}

}  // namespace ioct::host::nrrd_detail
