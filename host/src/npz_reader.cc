#include "ioct/host/npz_reader.h"

#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <stdexcept>

#include "checked_size.h"
#include "ioct/proto/check.h"
#include "zlib_inflate.h"

namespace ioct::host {
namespace {

FileStatus Format(const std::string& what) { return {FileCode::kFormat, what}; }

std::uint16_t Le16(const std::uint8_t* p) { return static_cast<std::uint16_t>(p[0] | (p[1] << 8)); }
std::uint32_t Le32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
std::uint64_t Le64(const std::uint8_t* p) {
  return static_cast<std::uint64_t>(Le32(p)) | (static_cast<std::uint64_t>(Le32(p + 4)) << 32);
}

FileStatus ReadWholeFile(const std::string& path, std::vector<std::uint8_t>* bytes) {
  std::ifstream file(path, std::ios::binary | std::ios::ate);
  if (!file) return {FileCode::kIo, path + ": cannot open: " + std::strerror(errno)};
  const std::streamoff size = file.tellg();
  if (size < 0) return {FileCode::kIo, path + ": cannot determine the size"};
  bytes->resize(static_cast<std::size_t>(size));
  file.seekg(0);
  if (size > 0 && !file.read(reinterpret_cast<char*>(bytes->data()), size)) {
    return {FileCode::kIo, path + ": read failed after " + std::to_string(file.gcount()) + " bytes"};
  }
  return FileStatus::Ok();
}

// Finds the value text after 'key': in a numpy header dict literal.
bool HeaderValue(const std::string& header, const std::string& key, std::string* value) {
  std::size_t at = header.find("'" + key + "'");
  if (at == std::string::npos) at = header.find("\"" + key + "\"");
  if (at == std::string::npos) return false;
  at = header.find(':', at);
  if (at == std::string::npos) return false;
  ++at;
  while (at < header.size() && header[at] == ' ') ++at;
  if (at >= header.size()) return false;
  std::size_t end = at;
  if (header[at] == '(') {
    end = header.find(')', at);
    if (end == std::string::npos) return false;
    ++end;
  } else if (header[at] == '\'' || header[at] == '"') {
    end = header.find(header[at], at + 1);
    if (end == std::string::npos) return false;
    ++end;
  } else {
    while (end < header.size() && header[end] != ',' && header[end] != '}') ++end;
  }
  *value = header.substr(at, end - at);
  while (!value->empty() && value->back() == ' ') value->pop_back();
  return true;
}

// Inflates one raw-deflate member of `compressed` bytes that declares `expected` uncompressed bytes,
// refusing a declaration the data cannot hold before allocating anything.
FileStatus Inflate(const std::uint8_t* data, std::size_t compressed, std::uint64_t expected,
                   std::vector<std::uint8_t>* out, const std::string& name) {
  if (expected > MaxInflatedBytes(compressed)) {
    return Format(name + ": " + std::to_string(compressed) + " compressed bytes cannot hold the " +
                  std::to_string(expected) + " bytes declared (deflate expands at most 1032:1)");
  }
  std::size_t offered = 0;
  const CompressedSource source = [&](std::uint8_t* buffer, std::size_t capacity) {
    const std::size_t take = std::min(capacity, compressed - offered);
    std::memcpy(buffer, data + offered, take);
    offered += take;
    return take;
  };
  const InflateRequest request{
      .window_bits = -MAX_WBITS, .skip_bytes = 0, .expected_bytes = expected, .require_stream_end = true};
  if (const std::string problem = InflateGrowing(source, request, out); !problem.empty()) {
    return Format(name + ": deflate data: " + problem);
  }
  return FileStatus::Ok();
}

}  // namespace

std::size_t NpyArray::element_count() const {
  std::uint64_t count = 1;
  for (const std::size_t extent : shape) {
    const std::optional<std::uint64_t> next = CheckedMul(count, extent);
    IOCT_CHECK(next.has_value(), "NpyArray::element_count: the shape's product overflows 64 bits");
    count = *next;
  }
  return static_cast<std::size_t>(count);
}

std::size_t NpyArray::element_bytes() const {
  switch (dtype) {
    case NpyDtype::kUint8:
      return 1;
    case NpyDtype::kUint16:
      return 2;
    case NpyDtype::kFloat32:
      return 4;
    case NpyDtype::kFloat64:
      return 8;
  }
  return 1;
}

double NpyArray::FlatAt(std::size_t index) const {
  IOCT_CHECK(index < element_count(),
             "NpyArray::FlatAt(" + std::to_string(index) + ") of " + std::to_string(element_count()));
  const std::uint8_t* p = bytes.data() + index * element_bytes();
  switch (dtype) {
    case NpyDtype::kUint8:
      return *p;
    case NpyDtype::kUint16:
      return Le16(p);
    case NpyDtype::kFloat32: {
      const std::uint32_t bits = Le32(p);
      float value;
      std::memcpy(&value, &bits, 4);
      return value;
    }
    case NpyDtype::kFloat64: {
      const std::uint64_t bits = Le64(p);
      double value;
      std::memcpy(&value, &bits, 8);
      return value;
    }
  }
  return 0.0;
}

double NpyArray::At(std::span<const std::size_t> index) const {
  IOCT_CHECK(index.size() == shape.size(), "NpyArray::At: " + std::to_string(index.size()) + " indices for " +
                                               std::to_string(shape.size()) + " dims");
  std::size_t flat = 0;
  const std::size_t n = shape.size();
  for (std::size_t step = 0; step < n; ++step) {
    // C order: last index fastest; Fortran order: first index fastest.
    const std::size_t d = fortran_order ? n - 1 - step : step;
    IOCT_CHECK(index[d] < shape[d], "NpyArray::At: index " + std::to_string(index[d]) + " on axis " +
                                        std::to_string(d) + " of extent " + std::to_string(shape[d]));
    flat = flat * shape[d] + index[d];
  }
  return FlatAt(flat);
}

FileStatus ParseNpy(std::span<const std::uint8_t> bytes, NpyArray* array) {
  static constexpr std::uint8_t kMagic[6] = {0x93, 'N', 'U', 'M', 'P', 'Y'};
  if (bytes.size() < 10 || std::memcmp(bytes.data(), kMagic, 6) != 0)
    return Format("not an .npy (bad magic)");
  const int major = bytes[6];
  std::size_t header_length = 0;
  std::size_t header_start = 0;
  if (major == 1) {
    header_length = Le16(bytes.data() + 8);
    header_start = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) return Format(".npy header truncated");
    header_length = Le32(bytes.data() + 8);
    header_start = 12;
  } else {
    return {FileCode::kUnsupported, ".npy format version " + std::to_string(major) + "; expected 1, 2 or 3"};
  }
  if (!RangeInside(header_start, header_length, bytes.size()))
    return Format(".npy header longer than the data");
  const std::string header(reinterpret_cast<const char*>(bytes.data() + header_start), header_length);
  std::string descr, fortran, shape_text;
  if (!HeaderValue(header, "descr", &descr) || !HeaderValue(header, "fortran_order", &fortran) ||
      !HeaderValue(header, "shape", &shape_text)) {
    return Format(".npy header lacks descr, fortran_order or shape: " + header);
  }
  if (descr.size() < 2) return Format(".npy descr " + descr);
  descr = descr.substr(1, descr.size() - 2);
  if (descr == "|u1" || descr == "<u1") {
    array->dtype = NpyDtype::kUint8;
  } else if (descr == "<u2") {
    array->dtype = NpyDtype::kUint16;
  } else if (descr == "<f4") {
    array->dtype = NpyDtype::kFloat32;
  } else if (descr == "<f8") {
    array->dtype = NpyDtype::kFloat64;
  } else {
    return {FileCode::kUnsupported, ".npy dtype '" + descr + "'; accepted: '|u1', '<u2', '<f4', '<f8'"};
  }
  if (fortran == "True") {
    array->fortran_order = true;
  } else if (fortran == "False") {
    array->fortran_order = false;
  } else {
    return Format(".npy fortran_order " + fortran);
  }
  array->shape.clear();
  if (shape_text.size() < 2 || shape_text.front() != '(' || shape_text.back() != ')')
    return Format(".npy shape " + shape_text);
  std::size_t at = 1;
  while (at < shape_text.size() - 1) {
    while (at < shape_text.size() - 1 && (shape_text[at] == ' ' || shape_text[at] == ',')) ++at;
    if (at >= shape_text.size() - 1) break;
    std::size_t end = at;
    while (end < shape_text.size() - 1 && std::isdigit(static_cast<unsigned char>(shape_text[end]))) ++end;
    if (end == at || end - at > 12) return Format(".npy shape " + shape_text);
    array->shape.push_back(static_cast<std::size_t>(std::stoull(shape_text.substr(at, end - at))));
    at = end;
  }
  const std::size_t data_start = header_start + header_length;
  std::optional<std::uint64_t> wanted = array->element_bytes();
  for (const std::size_t extent : array->shape) wanted = wanted ? CheckedMul(*wanted, extent) : wanted;
  if (!wanted || *wanted > bytes.size() - data_start) {
    const std::string needed = wanted ? std::to_string(*wanted) : std::string("over 2^64");
    array->shape.clear();  // element_count() must not see a shape whose product overflows
    return Format(".npy data: " + std::to_string(bytes.size() - data_start) + " bytes for shape " +
                  shape_text + " of '" + descr + "', which needs " + needed);
  }
  const std::size_t data_bytes = static_cast<std::size_t>(*wanted);
  array->bytes.assign(bytes.begin() + static_cast<std::ptrdiff_t>(data_start),
                      bytes.begin() + static_cast<std::ptrdiff_t>(data_start + data_bytes));
  return FileStatus::Ok();
}

FileStatus ReadNpz(const std::string& path, std::map<std::string, NpyArray>* members) {
  std::vector<std::uint8_t> file;
  if (FileStatus status = ReadWholeFile(path, &file); !status.ok()) return status;
  const std::size_t size = file.size();
  const auto fail = [&](const std::string& what) { return Format(path + ": " + what); };
  // End of central directory record: 22 bytes plus a comment of up to 65535 bytes.
  if (size < 22) return fail("too short for a zip archive");
  std::size_t eocd = std::string::npos;
  const std::size_t lowest = size > 22 + 65535 ? size - 22 - 65535 : 0;
  for (std::size_t at = size - 22 + 1; at-- > lowest;) {
    if (Le32(file.data() + at) == 0x06054b50) {
      eocd = at;
      break;
    }
  }
  if (eocd == std::string::npos) return fail("no zip end-of-central-directory record");
  const std::uint8_t* e = file.data() + eocd;
  if (Le16(e + 4) != 0 || Le16(e + 6) != 0) return {FileCode::kUnsupported, path + ": multi-disk zip"};
  std::uint64_t entries = Le16(e + 10);
  std::uint64_t directory_size = Le32(e + 12);
  std::uint64_t directory_offset = Le32(e + 16);
  if (entries == 0xFFFF || directory_size == 0xFFFFFFFF || directory_offset == 0xFFFFFFFF) {
    // Zip64 end of central directory locator, 20 bytes before the EOCD.
    if (eocd < 20 || Le32(file.data() + eocd - 20) != 0x07064b50) return fail("zip64 locator missing");
    const std::uint64_t record = Le64(file.data() + eocd - 20 + 8);
    if (!RangeInside(record, 56, size)) {
      return fail("zip64 end-of-central-directory record at offset " + std::to_string(record) +
                  " lies outside the " + std::to_string(size) + "-byte file");
    }
    if (Le32(file.data() + record) != 0x06064b50) return fail("zip64 record missing");
    entries = Le64(file.data() + record + 32);
    directory_size = Le64(file.data() + record + 40);
    directory_offset = Le64(file.data() + record + 48);
  }
  if (!RangeInside(directory_offset, directory_size, size)) {
    return fail("central directory (" + std::to_string(directory_size) + " bytes at offset " +
                std::to_string(directory_offset) + ") outside the " + std::to_string(size) + "-byte file");
  }
  // Each entry takes at least 46 bytes: a count beyond that is a lie, not a reason to loop.
  if (entries > directory_size / 46) {
    return fail(std::to_string(entries) + " entries in a " + std::to_string(directory_size) +
                "-byte central directory (46 bytes each at least)");
  }
  members->clear();
  std::size_t at = static_cast<std::size_t>(directory_offset);
  std::vector<std::uint8_t> inflated;
  for (std::uint64_t entry = 0; entry < entries; ++entry) {
    if (!RangeInside(at, 46, size) || Le32(file.data() + at) != 0x02014b50) {
      return fail("bad central directory entry");
    }
    const std::uint8_t* c = file.data() + at;
    const std::uint16_t flags = Le16(c + 8);
    const std::uint16_t method = Le16(c + 10);
    const std::uint32_t crc = Le32(c + 16);
    std::uint64_t compressed = Le32(c + 20);
    std::uint64_t uncompressed = Le32(c + 24);
    const std::size_t name_length = Le16(c + 28);
    const std::size_t extra_length = Le16(c + 30);
    const std::size_t comment_length = Le16(c + 32);
    std::uint64_t local_offset = Le32(c + 42);
    if (at + 46 + name_length + extra_length + comment_length > size) return fail("central entry truncated");
    const std::string name(reinterpret_cast<const char*>(c + 46), name_length);
    // Zip64 extended information extra field (0x0001): the 0xFFFFFFFF fields, in this order.
    const std::uint8_t* x = c + 46 + name_length;
    for (std::size_t pos = 0; pos + 4 <= extra_length;) {
      const std::uint16_t id = Le16(x + pos);
      const std::uint16_t length = Le16(x + pos + 2);
      if (pos + 4 + length > extra_length) return fail(name + ": extra field truncated");
      if (id == 0x0001) {
        std::size_t field = pos + 4;
        const std::size_t end = pos + 4 + length;
        auto take = [&](std::uint64_t* value) {
          if (*value != 0xFFFFFFFF) return true;
          if (field + 8 > end) return false;
          *value = Le64(x + field);
          field += 8;
          return true;
        };
        if (!take(&uncompressed) || !take(&compressed) || !take(&local_offset)) {
          return fail(name + ": zip64 extra field too short");
        }
      }
      pos += 4 + length;
    }
    at += 46 + name_length + extra_length + comment_length;
    if (flags & 0x1) return {FileCode::kUnsupported, path + ": " + name + " is encrypted"};
    if (method != 0 && method != 8) {
      return {FileCode::kUnsupported, path + ": " + name + " uses compression method " +
                                          std::to_string(method) + "; accepted: 0 (stored), 8 (deflate)"};
    }
    if (!RangeInside(local_offset, 30, size) || Le32(file.data() + local_offset) != 0x04034b50) {
      return fail(name + ": bad local file header");
    }
    const std::uint8_t* l = file.data() + local_offset;
    const std::uint64_t data_offset = local_offset + 30 + Le16(l + 26) + Le16(l + 28);  // <= size + 2^17
    if (!RangeInside(data_offset, compressed, size)) {
      return fail(name + ": member data (" + std::to_string(compressed) + " bytes at offset " +
                  std::to_string(data_offset) + ") outside the file");
    }
    if (uncompressed > kMaxVolumeBytes) {
      return {FileCode::kUnsupported,
              path + ": " + name + ": " + std::to_string(uncompressed) + " bytes uncompressed; limit 4 GiB"};
    }
    const std::uint8_t* data = file.data() + data_offset;
    std::span<const std::uint8_t> npy;
    if (method == 0) {
      if (compressed != uncompressed) return fail(name + ": stored member with differing sizes");
      npy = {data, static_cast<std::size_t>(compressed)};
    } else {
      if (FileStatus status = Inflate(data, static_cast<std::size_t>(compressed), uncompressed, &inflated,
                                      path + ": " + name);
          !status.ok()) {
        return status;
      }
      npy = inflated;
    }
    const uLong actual_crc = crc32_z(crc32(0L, Z_NULL, 0), npy.data(), npy.size());
    if (actual_crc != crc) return fail(name + ": CRC-32 mismatch");
    if (name.size() < 4 || name.substr(name.size() - 4) != ".npy") continue;
    NpyArray array;
    if (FileStatus status = ParseNpy(npy, &array); !status.ok()) {
      return {status.code(), path + ": " + name + ": " + status.message()};
    }
    (*members)[name.substr(0, name.size() - 4)] = std::move(array);
  }
  return FileStatus::Ok();
}

void NeedleNpzOptions::Validate() const {
  auto check = [](const char* name, double value) {
    if (!std::isfinite(value) || value <= 0.0 || value > 1e5) {
      throw std::invalid_argument(std::string("NeedleNpzOptions::Validate: ") + name + " = " +
                                  std::to_string(value) + "; expected a finite value in (0, 1e5] um");
    }
  };
  check("spacing_x_um", spacing_x_um);
  check("spacing_y_um", spacing_y_um);
  check("spacing_z_um", spacing_z_um);
  if (volume_member.empty())
    throw std::invalid_argument("NeedleNpzOptions::Validate: volume_member is empty");
}

FileStatus ReadNeedleVolumeNpz(const std::string& path, const NeedleNpzOptions& options, Volume* volume,
                               NeedleRobotPose* pose) {
  options.Validate();
  std::map<std::string, NpyArray> members;
  if (FileStatus status = ReadNpz(path, &members); !status.ok()) return status;
  const auto found = members.find(options.volume_member);
  if (found == members.end()) return Format(path + ": no member '" + options.volume_member + ".npy'");
  const NpyArray& array = found->second;
  if (array.shape.size() != 3) {
    return Format(path + ": '" + options.volume_member + "' has " + std::to_string(array.shape.size()) +
                  " dimensions; expected 3 (depth, y, x)");
  }
  if (array.dtype != NpyDtype::kUint8 && array.dtype != NpyDtype::kUint16) {
    return {FileCode::kUnsupported, path + ": '" + options.volume_member + "' is not uint8 or uint16"};
  }
  if (array.shape[0] > (1u << 16) || array.shape[1] > (1u << 16) || array.shape[2] > (1u << 16) ||
      array.element_count() == 0) {
    return Format(path + ": implausible shape");
  }
  VolumeGeometry g;
  g.samples_per_ascan = static_cast<int>(array.shape[0]);
  g.bscan_count = static_cast<int>(array.shape[1]);
  g.ascan_count = static_cast<int>(array.shape[2]);
  g.spacing_x_um = options.spacing_x_um;
  g.spacing_y_um = options.spacing_y_um;
  g.spacing_z_um = options.spacing_z_um;
  const SampleType type = array.dtype == NpyDtype::kUint8 ? SampleType::kUint8 : SampleType::kUint16;
  volume->Reset(g, type);
  // Element (k, y, x) at memory position stride_k * k + stride_y * y + stride_x * x.
  const std::size_t depth = array.shape[0], ny = array.shape[1], nx = array.shape[2];
  const std::size_t stride_k = array.fortran_order ? 1 : ny * nx;
  const std::size_t stride_y = array.fortran_order ? depth : nx;
  const std::size_t stride_x = array.fortran_order ? depth * ny : 1;
  const std::size_t bytes_per = array.element_bytes();
  std::uint8_t* out = volume->bytes().data();
  for (std::size_t j = 0; j < ny; ++j) {
    for (std::size_t i = 0; i < nx; ++i) {
      std::uint8_t* ascan = out + g.ascan_offset(static_cast<int>(i), static_cast<int>(j)) * bytes_per;
      const std::size_t base = j * stride_y + i * stride_x;
      if (stride_k == 1) {
        std::memcpy(ascan, array.bytes.data() + base * bytes_per, depth * bytes_per);
      } else {
        for (std::size_t k = 0; k < depth; ++k) {
          std::memcpy(ascan + k * bytes_per, array.bytes.data() + (base + k * stride_k) * bytes_per,
                      bytes_per);
        }
      }
    }
  }
  if (pose != nullptr) {
    *pose = {};
    const auto p = members.find(options.pose_member);
    if (p != members.end() && p->second.element_count() == 6) {
      pose->present = true;
      for (std::size_t n = 0; n < 6; ++n) pose->values[n] = p->second.FlatAt(n);
    }
  }
  return FileStatus::Ok();
}

}  // namespace ioct::host
