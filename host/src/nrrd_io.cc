#include "ioct/host/nrrd_io.h"

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "checked_size.h"
#include "nrrd_gzip.h"

namespace ioct::host {
namespace {

// Header reads stop here; a volume header is a few hundred bytes.
constexpr std::size_t kMaxHeaderBytes = 1u << 20;

FileStatus Io(const std::string& path, const std::string& what) {
  return {FileCode::kIo, path + ": " + what + ": " + std::strerror(errno)};
}
FileStatus Format(const std::string& path, const std::string& what) {
  return {FileCode::kFormat, path + ": " + what};
}
FileStatus Unsupported(const std::string& path, const std::string& what) {
  return {FileCode::kUnsupported, path + ": " + what};
}

std::string Trim(const std::string& text) {
  const auto begin = text.find_first_not_of(" \t\r\n");
  if (begin == std::string::npos) return {};
  const auto end = text.find_last_not_of(" \t\r\n");
  return text.substr(begin, end - begin + 1);
}

std::string FormatNumber(double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.17g", value);
  return buffer;
}

// Millimetres from the file -> micrometres, rounded to 1e-6 um so that 0.0025 mm reads back as 2.5 um.
double UmFromMm(double mm) { return std::round(mm * 1000.0 * 1e6) / 1e6; }

struct FileCloser {
  void operator()(std::FILE* file) const { std::fclose(file); }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

FileStatus WriteAll(std::FILE* file, const void* data, std::size_t size, const std::string& path) {
  if (size > 0 && std::fwrite(data, 1, size, file) != size) return Io(path, "write failed");
  return {};
}

struct ParsedHeader {
  std::string type;
  int dimension = 0;
  std::vector<long long> sizes;
  std::array<double, 3> spacing_mm{0.0, 0.0, 0.0};
  bool has_spacing = false;
  int spacings_count = 3;
  std::string encoding = "raw";
  std::string endian = "little";
  long long byte_skip = 0;
  long long line_skip = 0;
  std::string data_file;
  NrrdHeaderInfo info;
};

FileStatus ParseTriples(const std::string& path, const std::string& value,
                        std::array<std::array<double, 3>, 3>* out) {
  std::size_t position = 0;
  for (int axis = 0; axis < 3; ++axis) {
    const auto open = value.find('(', position);
    const auto close = value.find(')', open == std::string::npos ? position : open);
    if (open == std::string::npos || close == std::string::npos) {
      return Format(path, "space directions '" + value + "': expected three vectors (a,b,c)");
    }
    std::string inner = value.substr(open + 1, close - open - 1);
    std::replace(inner.begin(), inner.end(), ',', ' ');
    std::istringstream stream(inner);
    for (int c = 0; c < 3; ++c) {
      if (!(stream >> (*out)[axis][c])) {
        return Format(path, "space directions '" + value + "': vector " + std::to_string(axis) +
                                " needs three numbers");
      }
    }
    position = close + 1;
  }
  return {};
}

FileStatus ParseField(const std::string& path, const std::string& field, const std::string& value,
                      ParsedHeader* header) {
  std::istringstream stream(value);
  if (field == "type") {
    header->type = value;
  } else if (field == "dimension") {
    if (!(stream >> header->dimension)) return Format(path, "dimension '" + value + "' is not a number");
  } else if (field == "sizes") {
    long long size = 0;
    while (stream >> size) header->sizes.push_back(size);
  } else if (field == "space directions") {
    FileStatus status = ParseTriples(path, value, &header->info.space_directions_mm);
    if (!status.ok()) return status;
    for (int axis = 0; axis < 3; ++axis) {
      const auto& d = header->info.space_directions_mm[axis];
      header->spacing_mm[axis] = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    }
    header->has_spacing = true;
  } else if (field == "spacings") {
    // Counted against "dimension" once the whole header is read.
    double spacing = 0.0;
    int axis = 0;
    while (stream >> spacing) {
      if (axis < 3) header->spacing_mm[axis] = spacing;
      ++axis;
    }
    header->spacings_count = axis;
    header->has_spacing = true;
  } else if (field == "encoding") {
    header->encoding = value;
  } else if (field == "endian") {
    header->endian = value;
  } else if (field == "byte skip") {
    if (!(stream >> header->byte_skip)) return Format(path, "byte skip '" + value + "' is not a number");
  } else if (field == "line skip") {
    if (!(stream >> header->line_skip) || header->line_skip < 0) {
      return Format(path, "line skip '" + value + "': expected an integer >= 0");
    }
  } else if (field == "data file" || field == "datafile") {
    if (value.rfind("LIST", 0) == 0 || value.find('%') != std::string::npos) {
      return Unsupported(path, "data file '" + value + "': only one detached file is supported");
    }
    header->data_file = value;
  } else if (field == "space") {
    header->info.space = value;
  } else if (field == "space origin") {
    std::string inner = value;
    std::replace_if(
        inner.begin(), inner.end(), [](char c) { return c == '(' || c == ')' || c == ','; }, ' ');
    std::istringstream origin(inner);
    for (auto& c : header->info.space_origin_mm) {
      if (!(origin >> c)) return Format(path, "space origin '" + value + "': expected (x,y,z)");
    }
  } else if (field == "kinds") {
    std::string kind;
    while (stream >> kind) {
      if (kind != "domain" && kind != "space" && kind != "???" && kind != "none") {
        return Unsupported(path,
                           "kinds '" + value + "': only scalar volumes (domain/space axes) are supported");
      }
    }
  } else if (field == "space dimension" || field == "space units" || field == "centerings" ||
             field == "centers" || field == "content" || field == "thicknesses" || field == "labels" ||
             field == "units" || field == "measurement frame" || field == "sample units" || field == "min" ||
             field == "max" || field == "old min" || field == "old max" || field == "axis mins" ||
             field == "axis maxs") {
    // Descriptive only.
  } else {
    return Unsupported(path, "header field '" + field + "' is not supported by this reader");
  }
  return {};
}

FileStatus ReadHeader(const std::string& path, std::FILE* file, ParsedHeader* header, long* data_offset) {
  char line_buffer[8192];
  if (!std::fgets(line_buffer, sizeof line_buffer, file)) return Format(path, "empty file");
  const std::string magic = Trim(line_buffer);
  if (magic.size() != 8 || magic.rfind("NRRD000", 0) != 0 || magic[7] < '1' || magic[7] > '5') {
    return Format(path, "magic '" + magic.substr(0, 16) + "': expected NRRD0001..NRRD0005");
  }
  std::size_t header_bytes = magic.size();
  bool blank_line_seen = false;
  while (std::fgets(line_buffer, sizeof line_buffer, file)) {
    const std::string line = Trim(line_buffer);
    header_bytes += std::strlen(line_buffer);
    if (header_bytes > kMaxHeaderBytes) return Format(path, "header longer than 1 MiB");
    if (line.empty()) {
      blank_line_seen = true;
      break;
    }
    if (line[0] == '#') continue;
    const auto key_value = line.find(":=");
    const auto field = line.find(": ");
    if (key_value != std::string::npos && (field == std::string::npos || key_value < field)) {
      header->info.key_values[line.substr(0, key_value)] = line.substr(key_value + 2);
      continue;
    }
    if (field == std::string::npos)
      return Format(path, "header line '" + line + "' is neither field nor key:=value");
    FileStatus status = ParseField(path, line.substr(0, field), Trim(line.substr(field + 2)), header);
    if (!status.ok()) return status;
  }
  if (!blank_line_seen && header->data_file.empty()) {
    return Format(path, "header ends without the blank line before the data");
  }
  *data_offset = std::ftell(file);
  return {};
}

}  // namespace

void NrrdWriteOptions::Validate() const {
  if (gzip_level < 1 || gzip_level > 9) {
    throw std::invalid_argument("NrrdWriteOptions::Validate: gzip_level = " + std::to_string(gzip_level) +
                                "; expected 1..9");
  }
  for (const auto& [key, value] : key_values) {
    if (key.empty() || key.find(":=") != std::string::npos || key.find('\n') != std::string::npos ||
        value.find('\n') != std::string::npos) {
      throw std::invalid_argument("NrrdWriteOptions::Validate: key '" + key +
                                  "'; expected a non-empty key without ':=' and no newline in key or value");
    }
  }
}

FileStatus WriteNrrd(const std::string& path, const Volume& volume, const NrrdWriteOptions& options) {
  options.Validate();
  const VolumeGeometry& g = volume.geometry();
  std::ostringstream header;
  header << "NRRD0004\n"
         << "# ioct volume (host/nrrd_io.h): axis 0 = depth k (optical path), 1 = A-scan i, 2 = B-scan j\n"
         << "type: " << (volume.sample_type() == SampleType::kUint8 ? "uint8" : "uint16") << "\n"
         << "dimension: 3\n"
         << "space: left-posterior-superior\n"
         << "sizes: " << g.samples_per_ascan << " " << g.ascan_count << " " << g.bscan_count << "\n"
         << "space directions: (0,0," << FormatNumber(-g.spacing_z_um / 1000.0) << ") ("
         << FormatNumber(g.spacing_x_um / 1000.0) << ",0,0) (0," << FormatNumber(-g.spacing_y_um / 1000.0)
         << ",0)\n"
         << "kinds: domain domain domain\n"
         << "endian: little\n"
         << "encoding: " << (options.encoding == NrrdEncoding::kGzip ? "gzip" : "raw") << "\n"
         << "space units: \"mm\" \"mm\" \"mm\"\n"
         << "space origin: (0,0,0)\n"
         << "ioct_lost_bscans:=";
  const std::vector<int> lost = volume.LostBScans();
  for (std::size_t n = 0; n < lost.size(); ++n) header << (n ? " " : "") << lost[n];
  header << "\n";
  for (const auto& [key, value] : options.key_values) header << key << ":=" << value << "\n";
  header << "\n";

  File file(std::fopen(path.c_str(), "wb"));
  if (!file) return Io(path, "cannot open for writing");
  const std::string text = header.str();
  FileStatus status = WriteAll(file.get(), text.data(), text.size(), path);
  if (!status.ok()) return status;
  // Volume bytes are little-endian already (volume.h); this code runs on little-endian hosts only.
  static_assert(std::endian::native == std::endian::little, "NRRD writer assumes a little-endian host");
  status = options.encoding == NrrdEncoding::kGzip
               ? nrrd_detail::WriteGzip(file.get(), volume.bytes(), options.gzip_level, path)
               : WriteAll(file.get(), volume.bytes().data(), volume.bytes().size(), path);
  if (!status.ok()) return status;
  if (std::fclose(file.release()) != 0) return Io(path, "close failed");
  return {};
}

FileStatus ReadNrrd(const std::string& path, Volume* volume, NrrdHeaderInfo* info) {
  File file(std::fopen(path.c_str(), "rb"));
  if (!file) return Io(path, "cannot open");
  ParsedHeader header;
  long data_offset = 0;
  FileStatus status = ReadHeader(path, file.get(), &header, &data_offset);
  if (!status.ok()) return status;

  SampleType type;
  const std::string& t = header.type;
  if (t == "uchar" || t == "unsigned char" || t == "uint8" || t == "uint8_t") {
    type = SampleType::kUint8;
  } else if (t == "ushort" || t == "unsigned short" || t == "unsigned short int" || t == "uint16" ||
             t == "uint16_t") {
    type = SampleType::kUint16;
  } else {
    return Unsupported(path, "type '" + t + "': accepted uint8 (uchar) or uint16 (ushort)");
  }
  if (header.dimension != 3 || header.sizes.size() != 3) {
    return Unsupported(path, "dimension " + std::to_string(header.dimension) + " with " +
                                 std::to_string(header.sizes.size()) + " sizes: accepted dimension 3");
  }
  for (long long size : header.sizes) {
    if (size < 1 || size > (1 << 24))
      return Format(path, "size " + std::to_string(size) + ": accepted 1..2^24");
  }
  if (header.spacings_count != 3) return Format(path, "spacings: expected three numbers (mm)");
  if (!header.has_spacing) return Unsupported(path, "no 'space directions' or 'spacings': spacing unknown");
  for (double s : header.spacing_mm) {
    if (!std::isfinite(s) || s <= 0.0) {
      return Format(path, "axis spacing " + FormatNumber(s) + " mm: expected finite and > 0");
    }
  }
  std::string encoding = header.encoding;
  if (encoding == "gz") encoding = "gzip";
  if (encoding != "raw" && encoding != "gzip") {
    return Unsupported(path, "encoding '" + header.encoding + "': accepted raw, gzip");
  }
  if (header.endian != "little" && header.endian != "big") {
    return Format(path, "endian '" + header.endian + "': accepted little, big");
  }
  if (header.byte_skip < -1 || (header.byte_skip == -1 && encoding != "raw")) {
    return Format(path, "byte skip " + std::to_string(header.byte_skip) + ": accepted >= 0, or -1 with raw");
  }
  const std::optional<std::uint64_t> checked_bytes = CheckedProduct(
      {static_cast<std::uint64_t>(header.sizes[0]), static_cast<std::uint64_t>(header.sizes[1]),
       static_cast<std::uint64_t>(header.sizes[2]), SampleBytes(type)});
  if (!checked_bytes || *checked_bytes > kMaxVolumeBytes) {
    return Unsupported(path, "sizes " + std::to_string(header.sizes[0]) + " " +
                                 std::to_string(header.sizes[1]) + " " + std::to_string(header.sizes[2]) +
                                 " of " + std::to_string(SampleBytes(type)) + "-byte samples: " +
                                 (checked_bytes ? std::to_string(*checked_bytes) : std::string("over 2^64")) +
                                 " bytes of data; limit 4 GiB");
  }
  const std::uint64_t bytes = *checked_bytes;

  std::vector<int> lost;
  if (auto it = header.info.key_values.find("ioct_lost_bscans"); it != header.info.key_values.end()) {
    std::istringstream stream(it->second);
    std::string token;
    while (stream >> token) {
      char* end = nullptr;
      const long j = std::strtol(token.c_str(), &end, 10);
      if (*end != '\0' || j < 0 || j >= header.sizes[2]) {
        return Format(path, "ioct_lost_bscans entry '" + token + "': expected j in [0, " +
                                std::to_string(header.sizes[2] - 1) + "]");
      }
      lost.push_back(static_cast<int>(j));
    }
  }

  // Detached data: reopen that file (relative to the header's folder) and start at its beginning.
  std::string data_path = path;
  if (!header.data_file.empty()) {
    std::filesystem::path detached(header.data_file);
    if (detached.is_relative()) detached = std::filesystem::path(path).parent_path() / detached;
    data_path = detached.string();
    // A FIFO or device (/dev/stdin, /dev/zero) would block or never end: only regular files.
    std::error_code error;
    if (!std::filesystem::is_regular_file(detached, error)) {
      return Unsupported(path, "data file '" + header.data_file + "' is not a regular file");
    }
    file.reset(std::fopen(data_path.c_str(), "rb"));
    if (!file) return Io(data_path, "cannot open detached data file");
    data_offset = 0;
  }
  if (std::fseek(file.get(), data_offset, SEEK_SET) != 0) return Io(data_path, "seek failed");
  for (long long n = 0; n < header.line_skip; ++n) {
    int c;
    while ((c = std::fgetc(file.get())) != EOF && c != '\n') {
    }
    if (c == EOF)
      return Format(data_path, "line skip " + std::to_string(header.line_skip) + " past end of file");
  }

  VolumeGeometry geometry;
  geometry.samples_per_ascan = static_cast<int>(header.sizes[0]);
  geometry.ascan_count = static_cast<int>(header.sizes[1]);
  geometry.bscan_count = static_cast<int>(header.sizes[2]);
  geometry.spacing_z_um = UmFromMm(header.spacing_mm[0]);
  geometry.spacing_x_um = UmFromMm(header.spacing_mm[1]);
  geometry.spacing_y_um = UmFromMm(header.spacing_mm[2]);
  if (geometry.spacing_x_um <= 0.0 || geometry.spacing_y_um <= 0.0 || geometry.spacing_z_um <= 0.0) {
    return Unsupported(path, "a spacing below 1e-6 um");
  }

  // Everything below is checked against the bytes the file still holds before anything is allocated.
  const long here = std::ftell(file.get());
  if (here < 0 || std::fseek(file.get(), 0, SEEK_END) != 0) return Io(data_path, "seek failed");
  const long file_size = std::ftell(file.get());
  if (file_size < here) return Io(data_path, "cannot determine the size");
  const std::uint64_t remaining = static_cast<std::uint64_t>(file_size - here);
  if (encoding == "raw") {
    // byte skip -1: the data are the last `bytes` bytes of the file.
    const std::uint64_t skip = header.byte_skip == -1 ? remaining - std::min(remaining, bytes)
                                                      : static_cast<std::uint64_t>(header.byte_skip);
    if (!RangeInside(skip, bytes, remaining)) {
      return Format(data_path, "raw data: " + std::to_string(remaining - std::min(remaining, skip)) +
                                   " bytes after the skip, " + std::to_string(bytes) + " needed");
    }
    volume->Reset(geometry, type);
    if (std::fseek(file.get(), here + static_cast<long>(skip), SEEK_SET) != 0)
      return Io(data_path, "seek failed");
    if (std::fread(volume->bytes().data(), 1, bytes, file.get()) != bytes)
      return Io(data_path, "read failed");
  } else {
    const std::uint64_t wanted =
        CheckedAdd(bytes, static_cast<std::uint64_t>(header.byte_skip)).value_or(UINT64_MAX);
    if (wanted > MaxInflatedBytes(remaining)) {
      return Format(data_path, "gzip data: " + std::to_string(remaining) +
                                   " compressed bytes cannot hold the " + std::to_string(wanted) +
                                   " bytes the header declares (byte skip included; " +
                                   "deflate expands at most 1032:1)");
    }
    if (std::fseek(file.get(), here, SEEK_SET) != 0) return Io(data_path, "seek failed");
    std::vector<std::uint8_t> samples;
    status = nrrd_detail::Inflate(file.get(), bytes, header.byte_skip, &samples, data_path);
    if (!status.ok()) return status;
    volume->Reset(geometry, type, std::move(samples));
  }
  if (type == SampleType::kUint16 && header.endian == "big") {
    for (auto& sample : volume->u16()) sample = static_cast<std::uint16_t>((sample << 8) | (sample >> 8));
  }
  for (int j : lost) volume->set_bscan_present(j, false);
  header.info.encoding = encoding;
  if (info) *info = std::move(header.info);
  return {};
}

}  // namespace ioct::host
