#include "nrrd_gzip.h"

#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <vector>

namespace ioct::host::nrrd_detail {
namespace {

constexpr std::size_t kChunkBytes = 1u << 20;

NrrdStatus WriteAll(std::FILE* file, const void* data, std::size_t size, const std::string& path) {
  if (size > 0 && std::fwrite(data, 1, size, file) != size) {
    return {NrrdCode::kIo, path + ": write failed: " + std::strerror(errno)};
  }
  return {};
}

NrrdStatus Format(const std::string& path, const std::string& what) {
  return {NrrdCode::kFormat, path + ": " + what};
}

}  // namespace

NrrdStatus WriteGzip(std::FILE* file, std::span<const std::uint8_t> data, int level,
                     const std::string& path) {
  z_stream stream{};
  // windowBits 15 + 16: gzip wrapper, as NRRD's "encoding: gzip" requires.
  if (deflateInit2(&stream, level, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK) {
    return {NrrdCode::kIo, path + ": deflateInit2 failed"};
  }
  std::vector<std::uint8_t> out(kChunkBytes);
  std::size_t offset = 0;
  NrrdStatus status;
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

NrrdStatus Inflate(std::FILE* file, std::span<std::uint8_t> out, long long byte_skip,
                   const std::string& path) {
  z_stream stream{};
  if (inflateInit2(&stream, 15 + 32) != Z_OK) return {NrrdCode::kIo, path + ": inflateInit2 failed"};
  std::vector<std::uint8_t> in(kChunkBytes);
  std::vector<std::uint8_t> skip(static_cast<std::size_t>(std::min<long long>(byte_skip, kChunkBytes)));
  long long to_skip = byte_skip;
  std::size_t produced = 0;
  int result = Z_OK;
  while (produced < out.size() && result != Z_STREAM_END) {
    if (stream.avail_in == 0) {
      const std::size_t got = std::fread(in.data(), 1, in.size(), file);
      if (got == 0) break;
      stream.next_in = in.data();
      stream.avail_in = static_cast<uInt>(got);
    }
    if (to_skip > 0) {
      stream.next_out = skip.data();
      stream.avail_out = static_cast<uInt>(std::min<long long>(to_skip, static_cast<long long>(skip.size())));
      const uInt before = stream.avail_out;
      result = inflate(&stream, Z_NO_FLUSH);
      to_skip -= before - stream.avail_out;
    } else {
      stream.next_out = out.data() + produced;
      stream.avail_out = static_cast<uInt>(std::min<std::size_t>(out.size() - produced, 1u << 30));
      const uInt before = stream.avail_out;
      result = inflate(&stream, Z_NO_FLUSH);
      produced += before - stream.avail_out;
    }
    if (result != Z_OK && result != Z_STREAM_END && result != Z_BUF_ERROR) {
      inflateEnd(&stream);
      return Format(path, std::string("gzip data corrupt: ") + (stream.msg ? stream.msg : "inflate failed"));
    }
  }
  inflateEnd(&stream);
  if (produced < out.size()) {
    return Format(path, "gzip data end after " + std::to_string(produced) + " of " +
                            std::to_string(out.size()) + " bytes");
  }
  return {};
}

}  // namespace ioct::host::nrrd_detail
