#include "ioct/host/service/igtl_messages.h"

#include <bit>
#include <cmath>
#include <cstring>

#include "ioct/host/service/igtl_crc64.h"
#include "ioct/proto/check.h"

namespace ioct::host::service::igtl {
namespace {

// Big-endian writer and reader of a byte buffer.
class Writer {
 public:
  explicit Writer(std::vector<std::uint8_t>* out) : out_(out) {}
  template <typename T>
  void Unsigned(T value) {
    std::uint8_t bytes[sizeof(T)];
    for (std::size_t n = 0; n < sizeof(T); ++n)
      bytes[n] = static_cast<std::uint8_t>(static_cast<std::uint64_t>(value) >> (8 * (sizeof(T) - 1 - n)));
    Append(bytes, sizeof(T));
  }
  void Append(const void* bytes, std::size_t count) {
    if (count == 0) return;
    const std::size_t at = out_->size();
    out_->resize(at + count);
    std::memcpy(out_->data() + at, bytes, count);
  }
  void Float(double value) { Unsigned(std::bit_cast<std::uint32_t>(static_cast<float>(value))); }
  // `text` in a field of `bytes` bytes, NUL-padded (not NUL-terminated when it fills the field).
  void Text(const std::string& text, std::size_t bytes) {
    IOCT_CHECK(text.size() <= bytes,
               "'" + text + "' is longer than its " + std::to_string(bytes) + "-byte field");
    Append(text.data(), text.size());
    out_->resize(out_->size() + bytes - text.size(), 0);
  }

 private:
  std::vector<std::uint8_t>* out_;
};

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> in) : in_(in) {}
  template <typename T>
  T Unsigned() {
    T value = 0;
    for (std::size_t n = 0; n < sizeof(T); ++n) value = static_cast<T>((value << 8) | in_[at_ + n]);
    at_ += sizeof(T);
    return value;
  }
  double Float() { return std::bit_cast<float>(Unsigned<std::uint32_t>()); }
  std::string Text(std::size_t bytes) {
    const char* begin = reinterpret_cast<const char*>(in_.data() + at_);
    at_ += bytes;
    return std::string(begin, strnlen(begin, bytes));
  }
  std::size_t left() const { return in_.size() - at_; }

 private:
  std::span<const std::uint8_t> in_;
  std::size_t at_ = 0;
};

}  // namespace

std::array<std::uint8_t, kHeaderBytes> PackHeader(const Header& header) {
  std::vector<std::uint8_t> bytes;
  Writer out(&bytes);
  out.Unsigned(header.version);
  out.Text(header.type, 12);
  out.Text(header.device_name, 20);
  out.Unsigned(header.timestamp);
  out.Unsigned(header.body_bytes);
  out.Unsigned(header.crc);
  std::array<std::uint8_t, kHeaderBytes> packed{};
  std::memcpy(packed.data(), bytes.data(), kHeaderBytes);
  return packed;
}

Header UnpackHeader(std::span<const std::uint8_t, kHeaderBytes> bytes) {
  Reader in(bytes);
  Header header;
  header.version = in.Unsigned<std::uint16_t>();
  header.type = in.Text(12);
  header.device_name = in.Text(20);
  header.timestamp = in.Unsigned<std::uint64_t>();
  header.body_bytes = in.Unsigned<std::uint64_t>();
  header.crc = in.Unsigned<std::uint64_t>();
  return header;
}

std::uint64_t TimestampFromUnixNs(std::int64_t unix_ns) {
  const std::uint64_t ns = static_cast<std::uint64_t>(unix_ns);
  const std::uint64_t seconds = ns / 1000000000ULL;
  const std::uint64_t fraction = ((ns % 1000000000ULL) << 32) / 1000000000ULL;
  return (seconds << 32) | fraction;
}

std::int64_t UnixNsFromTimestamp(std::uint64_t timestamp) {
  const std::uint64_t seconds = timestamp >> 32;
  const std::uint64_t fraction_ns = ((timestamp & 0xffffffffULL) * 1000000000ULL) >> 32;
  return static_cast<std::int64_t>(seconds * 1000000000ULL + fraction_ns);
}

bool MessageContent(const Header& header, std::span<const std::uint8_t> body,
                    std::span<const std::uint8_t>* content, std::string* why) {
  if (header.version == 1) {
    *content = body;
    return true;
  }
  if (header.version != 2) {
    *why = "header version " + std::to_string(header.version) + "; accepted: 1 or 2";
    return false;
  }
  // Version 2 extended header: its size (2), metadata header size (2), metadata size (4), message id (4).
  constexpr std::size_t kMinExtendedHeaderBytes = 12;
  if (body.size() < kMinExtendedHeaderBytes) {
    *why = "version 2 body of " + std::to_string(body.size()) + " bytes has no extended header (12 bytes)";
    return false;
  }
  Reader in(body);
  const std::size_t extended_bytes = in.Unsigned<std::uint16_t>();
  const std::size_t metadata_header_bytes = in.Unsigned<std::uint16_t>();
  const std::size_t metadata_bytes = in.Unsigned<std::uint32_t>();
  if (extended_bytes < kMinExtendedHeaderBytes ||
      extended_bytes + metadata_header_bytes + metadata_bytes > body.size()) {
    *why = "version 2 extended header (" + std::to_string(extended_bytes) + " bytes) and metadata (" +
           std::to_string(metadata_header_bytes) + " + " + std::to_string(metadata_bytes) +
           " bytes) do not fit in the body of " + std::to_string(body.size()) + " bytes";
    return false;
  }
  *content =
      body.subspan(extended_bytes, body.size() - extended_bytes - metadata_header_bytes - metadata_bytes);
  return true;
}

std::shared_ptr<const OutgoingMessage> MakeMessage(const std::string& type, const std::string& device_name,
                                                   std::uint64_t timestamp, std::vector<std::uint8_t> body,
                                                   std::span<const std::uint8_t> tail,
                                                   std::shared_ptr<const void> keep_alive) {
  auto message = std::make_shared<OutgoingMessage>();
  message->type = type;
  message->device_name = device_name;
  Header header;
  header.type = type;
  header.device_name = device_name;
  header.timestamp = timestamp;
  header.body_bytes = body.size() + tail.size();
  header.crc = Crc64(tail, Crc64(body));
  const auto packed = PackHeader(header);
  message->head.reserve(kHeaderBytes + body.size());
  message->head.assign(packed.begin(), packed.end());
  message->head.insert(message->head.end(), body.begin(), body.end());
  message->tail = tail;
  message->keep_alive = std::move(keep_alive);
  return message;
}

std::size_t ImageHeader::voxel_bytes() const {
  return static_cast<std::size_t>(size[0]) * size[1] * size[2] * (scalar_type == ScalarType::kUint8 ? 1 : 2);
}

std::vector<std::uint8_t> PackImageHeader(const ImageHeader& image) {
  std::vector<std::uint8_t> bytes;
  bytes.reserve(kImageHeaderBytes);
  Writer out(&bytes);
  out.Unsigned<std::uint16_t>(1);  // IMAGE body version
  out.Unsigned<std::uint8_t>(1);   // components
  out.Unsigned(static_cast<std::uint8_t>(image.scalar_type));
  out.Unsigned<std::uint8_t>(image.little_endian ? 2 : 1);
  out.Unsigned<std::uint8_t>(1);  // coordinate system: RAS
  for (std::uint16_t n : image.size) out.Unsigned(n);
  // tx ty tz sx sy sz nx ny nz: the axes scaled by their spacing; then the centre.
  for (int axis = 0; axis < 3; ++axis)
    for (int row = 0; row < 3; ++row) out.Float(image.directions_ras(row, axis) * image.spacing_mm[axis]);
  for (int row = 0; row < 3; ++row) out.Float(image.center_ras_mm[row]);
  for (int n = 0; n < 3; ++n) out.Unsigned<std::uint16_t>(0);  // sub-volume offset
  for (std::uint16_t n : image.size) out.Unsigned(n);          // sub-volume size: the whole image
  return bytes;
}

bool UnpackImageHeader(std::span<const std::uint8_t> content, ImageHeader* image, std::string* why) {
  if (content.size() < kImageHeaderBytes) {
    *why = "IMAGE body of " + std::to_string(content.size()) + " bytes; accepted: at least 72";
    return false;
  }
  Reader in(content);
  const auto version = in.Unsigned<std::uint16_t>();
  const auto components = in.Unsigned<std::uint8_t>();
  const auto scalar = in.Unsigned<std::uint8_t>();
  const auto endian = in.Unsigned<std::uint8_t>();
  const auto coordinate = in.Unsigned<std::uint8_t>();
  if (version != 1 || components != 1 || (scalar != 3 && scalar != 5) || (endian != 1 && endian != 2) ||
      coordinate != 1) {
    *why = "IMAGE version " + std::to_string(version) + ", " + std::to_string(components) +
           " components, scalar type " + std::to_string(scalar) + ", coordinate " +
           std::to_string(coordinate) +
           "; accepted: version 1, 1 component, uint8 (3) or uint16 (5), RAS (1)";
    return false;
  }
  image->scalar_type = static_cast<ScalarType>(scalar);
  image->little_endian = endian == 2;
  for (auto& n : image->size) n = in.Unsigned<std::uint16_t>();
  Eigen::Matrix3d scaled;
  for (int axis = 0; axis < 3; ++axis)
    for (int row = 0; row < 3; ++row) scaled(row, axis) = in.Float();
  for (int row = 0; row < 3; ++row) image->center_ras_mm[row] = in.Float();
  for (int axis = 0; axis < 3; ++axis) {
    image->spacing_mm[axis] = scaled.col(axis).norm();
    image->directions_ras.col(axis) = scaled.col(axis) / image->spacing_mm[axis];
  }
  std::array<std::uint16_t, 3> offset{}, sub_size{};
  for (auto& n : offset) n = in.Unsigned<std::uint16_t>();
  for (auto& n : sub_size) n = in.Unsigned<std::uint16_t>();
  if (offset != std::array<std::uint16_t, 3>{} || sub_size != image->size) {
    *why = "IMAGE with a sub-volume; accepted: the whole image";
    return false;
  }
  if (in.left() < image->voxel_bytes()) {
    *why = "IMAGE body has " + std::to_string(in.left()) + " voxel bytes; its sizes need " +
           std::to_string(image->voxel_bytes());
    return false;
  }
  return true;
}

std::vector<std::uint8_t> PackTransform(const Eigen::Matrix4d& transform) {
  std::vector<std::uint8_t> bytes;
  Writer out(&bytes);
  for (int column = 0; column < 4; ++column)
    for (int row = 0; row < 3; ++row) out.Float(transform(row, column));
  return bytes;
}

bool UnpackTransform(std::span<const std::uint8_t> content, Eigen::Matrix4d* transform, std::string* why) {
  if (content.size() != 48) {
    *why = "TRANSFORM body of " + std::to_string(content.size()) + " bytes; accepted: 48";
    return false;
  }
  Reader in(content);
  transform->setIdentity();
  for (int column = 0; column < 4; ++column)
    for (int row = 0; row < 3; ++row) (*transform)(row, column) = in.Float();
  return true;
}

std::vector<std::uint8_t> PackPoints(const std::vector<PointElement>& points) {
  std::vector<std::uint8_t> bytes;
  bytes.reserve(points.size() * kPointElementBytes);
  Writer out(&bytes);
  for (const PointElement& point : points) {
    out.Text(point.name, 64);
    out.Text(point.group, 32);
    for (std::uint8_t c : point.rgba) out.Unsigned(c);
    for (int n = 0; n < 3; ++n) out.Float(point.p_ras_mm[n]);
    out.Float(point.radius_mm);
    out.Text(point.owner, 20);
  }
  return bytes;
}

bool UnpackPoints(std::span<const std::uint8_t> content, std::vector<PointElement>* points,
                  std::string* why) {
  if (content.size() % kPointElementBytes != 0) {
    *why = "POINT body of " + std::to_string(content.size()) + " bytes; accepted: a multiple of 136";
    return false;
  }
  points->clear();
  Reader in(content);
  while (in.left() > 0) {
    PointElement point;
    point.name = in.Text(64);
    point.group = in.Text(32);
    for (auto& c : point.rgba) c = in.Unsigned<std::uint8_t>();
    for (int n = 0; n < 3; ++n) point.p_ras_mm[n] = in.Float();
    point.radius_mm = in.Float();
    point.owner = in.Text(20);
    if (!point.p_ras_mm.allFinite()) {
      *why = "POINT '" + point.name + "' has a position that is not finite";
      return false;
    }
    points->push_back(std::move(point));
  }
  return true;
}

std::vector<std::uint8_t> PackString(const std::string& text) {
  IOCT_CHECK(text.size() < 65536, "STRING of " + std::to_string(text.size()) + " bytes");
  std::vector<std::uint8_t> bytes;
  Writer out(&bytes);
  out.Unsigned<std::uint16_t>(3);  // IANA MIBenum 3: US-ASCII
  out.Unsigned(static_cast<std::uint16_t>(text.size()));
  out.Append(text.data(), text.size());
  return bytes;
}

bool UnpackString(std::span<const std::uint8_t> content, std::string* text, std::string* why) {
  if (content.size() < 4) {
    *why = "STRING body of " + std::to_string(content.size()) + " bytes; accepted: at least 4";
    return false;
  }
  Reader in(content);
  (void)in.Unsigned<std::uint16_t>();  // the encoding: commands are ASCII, which UTF-8 (106) also is
  const std::size_t length = in.Unsigned<std::uint16_t>();
  if (length != in.left()) {
    *why = "STRING length " + std::to_string(length) + " but " + std::to_string(in.left()) + " bytes follow";
    return false;
  }
  text->assign(reinterpret_cast<const char*>(content.data() + 4), length);
  return true;
}

std::vector<std::uint8_t> PackStatus(const Status& status) {
  std::vector<std::uint8_t> bytes;
  Writer out(&bytes);
  out.Unsigned(status.code);
  out.Unsigned(static_cast<std::uint64_t>(status.subcode));
  out.Text(status.error_name.substr(0, 20), 20);
  out.Append(status.message.c_str(), status.message.size() + 1);  // with its NUL
  return bytes;
}

bool UnpackStatus(std::span<const std::uint8_t> content, Status* status, std::string* why) {
  if (content.size() < 31) {
    *why = "STATUS body of " + std::to_string(content.size()) + " bytes; accepted: at least 31";
    return false;
  }
  Reader in(content);
  status->code = in.Unsigned<std::uint16_t>();
  status->subcode = static_cast<std::int64_t>(in.Unsigned<std::uint64_t>());
  status->error_name = in.Text(20);
  status->message = in.Text(in.left());
  return true;
}

std::vector<std::uint8_t> PackPolyData(const PolyData& poly) {
  std::size_t line_bytes = 0;
  for (const auto& line : poly.lines) {
    for (std::uint32_t index : line)
      IOCT_CHECK(index < poly.points_ras_mm.size(), "POLYDATA line index " + std::to_string(index) + " of " +
                                                        std::to_string(poly.points_ras_mm.size()) +
                                                        " points");
    line_bytes += 4 * (1 + line.size());
  }
  std::vector<std::uint8_t> bytes;
  bytes.reserve(kPolyDataHeaderBytes + 12 * poly.points_ras_mm.size() + line_bytes);
  Writer out(&bytes);
  out.Unsigned(static_cast<std::uint32_t>(poly.points_ras_mm.size()));
  out.Unsigned<std::uint32_t>(0);  // vertices
  out.Unsigned<std::uint32_t>(0);
  out.Unsigned(static_cast<std::uint32_t>(poly.lines.size()));
  out.Unsigned(static_cast<std::uint32_t>(line_bytes));
  for (int n = 0; n < 5; ++n) out.Unsigned<std::uint32_t>(0);  // polygons, triangle strips, attributes
  for (const Eigen::Vector3d& p : poly.points_ras_mm)
    for (int axis = 0; axis < 3; ++axis) out.Float(p[axis]);
  for (const auto& line : poly.lines) {
    out.Unsigned(static_cast<std::uint32_t>(line.size()));
    for (std::uint32_t index : line) out.Unsigned(index);
  }
  return bytes;
}

}  // namespace ioct::host::service::igtl
