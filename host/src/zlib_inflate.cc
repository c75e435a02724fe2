#include "zlib_inflate.h"

#include <zlib.h>

#include <algorithm>
#include <array>

namespace ioct::host {
namespace {

constexpr std::size_t kChunkBytes = std::size_t{1} << 20;

// Ends the z_stream on every return path.
struct InflateStream {
  z_stream stream{};
  bool open = false;
  ~InflateStream() {
    if (open) inflateEnd(&stream);
  }
};

}  // namespace

std::string InflateGrowing(const CompressedSource& source, const InflateRequest& request,
                           std::vector<std::uint8_t>* out) {
  InflateStream z;
  if (inflateInit2(&z.stream, request.window_bits) != Z_OK) return "zlib inflateInit2 failed";
  z.open = true;
  std::vector<std::uint8_t> in(kChunkBytes);
  std::array<std::uint8_t, 4096> scratch{};  // skipped bytes, and the probe for data past the end
  out->clear();
  std::uint64_t skipped = 0;
  std::uint64_t produced = 0;
  bool input_done = false;
  int result = Z_OK;
  const std::uint64_t expected = request.expected_bytes;
  while (result != Z_STREAM_END) {
    const bool probing = skipped == request.skip_bytes && produced == expected;
    if (probing && !request.require_stream_end) break;
    if (z.stream.avail_in == 0 && !input_done) {
      const std::size_t got = source(in.data(), in.size());
      input_done = got == 0;
      z.stream.next_in = in.data();
      z.stream.avail_in = static_cast<uInt>(got);
    }
    std::uint8_t* target = scratch.data();
    std::size_t space = scratch.size();
    if (skipped < request.skip_bytes) {
      space = static_cast<std::size_t>(std::min<std::uint64_t>(space, request.skip_bytes - skipped));
    } else if (probing) {
      space = 1;  // any byte here is one too many
    } else {
      if (produced == out->size()) {
        // Grow as the data arrive: double, starting at one chunk, never past the declared size.
        const std::uint64_t grown =
            std::min<std::uint64_t>(expected, std::max<std::uint64_t>(2 * produced, kChunkBytes));
        out->reserve(static_cast<std::size_t>(grown));
        out->resize(static_cast<std::size_t>(grown));
      }
      target = out->data() + produced;
      space =
          static_cast<std::size_t>(std::min<std::uint64_t>(out->size() - produced, std::uint64_t{1} << 30));
    }
    z.stream.next_out = target;
    z.stream.avail_out = static_cast<uInt>(space);
    result = inflate(&z.stream, input_done ? Z_FINISH : Z_NO_FLUSH);
    const std::size_t written = space - z.stream.avail_out;
    if (probing && written > 0) {
      return "the stream holds more than the " + std::to_string(expected) + " bytes declared";
    }
    if (skipped < request.skip_bytes) {
      skipped += written;
    } else if (!probing) {
      produced += written;
    }
    if (result == Z_BUF_ERROR && input_done && written == 0) break;  // no progress possible
    if (result != Z_OK && result != Z_STREAM_END && result != Z_BUF_ERROR) {
      return std::string("deflate data corrupt: ") + (z.stream.msg ? z.stream.msg : "inflate failed");
    }
  }
  if (skipped < request.skip_bytes || produced < expected) {
    return "the stream ends after " + std::to_string(skipped + produced) + " of " +
           std::to_string(request.skip_bytes + expected) + " bytes";
  }
  if (request.require_stream_end && result != Z_STREAM_END) {
    return "the stream does not end after the " + std::to_string(expected) + " bytes declared";
  }
  out->resize(static_cast<std::size_t>(expected));
  return {};
}

}  // namespace ioct::host
