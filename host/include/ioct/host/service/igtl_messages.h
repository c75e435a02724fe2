#pragma once
/// @file OpenIGTLink messages as ioct-hostd sends and receives them (docs/slicer.md; the protocol as
/// published at openigtlink.org, "OpenIGTLink Protocol Description", versions 1 and 2): the 58-byte header,
/// and the bodies of IMAGE, TRANSFORM, POINT, STRING, STATUS and POLYDATA (sent only). Everything on the wire
/// is big-endian.
///
/// Sent: header version 1 only. Received: versions 1 and 2; of a version 2 body only the content counts
/// (its extended header and its metadata are skipped, MessageContent()).
///
/// Frames and units: the bodies carry 3D Slicer's RAS frame in millimetres as given; the mapping from the
/// volume frame V (um) is igtl_volume_image.h's.

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace ioct::host::service::igtl {

/// Bytes of a header: version (2), type (12), device name (20), timestamp (8), body size (8), CRC (8).
constexpr std::size_t kHeaderBytes = 58;
/// The header version this side sends.
constexpr std::uint16_t kSendVersion = 1;
/// Bytes of the IMAGE body's own header, before the voxels (version 1 IMAGE).
constexpr std::size_t kImageHeaderBytes = 72;
/// Bytes of one POINT element.
constexpr std::size_t kPointElementBytes = 136;

/// A message header.
struct Header {
  std::uint16_t version = kSendVersion;
  std::string type;             ///< "IMAGE", "TRANSFORM", ...: at most 12 characters
  std::string device_name;      ///< the node's name in 3D Slicer: at most 20 characters
  std::uint64_t timestamp = 0;  ///< seconds since 1970 << 32 | fraction of a second in 2^-32 s (UTC)
  std::uint64_t body_bytes = 0;
  std::uint64_t crc = 0;  ///< igtl_crc64.h over the body
};

/// The header's 58 bytes. Precondition: type <= 12 and device_name <= 20 characters (checked, aborts).
std::array<std::uint8_t, kHeaderBytes> PackHeader(const Header& header);
/// Reads a header as it is (names end at the first NUL); the caller checks version, size and CRC.
Header UnpackHeader(std::span<const std::uint8_t, kHeaderBytes> bytes);
/// The header timestamp of `unix_ns` nanoseconds since 1970 (UTC).
std::uint64_t TimestampFromUnixNs(std::int64_t unix_ns);
/// Nanoseconds since 1970 of a header timestamp.
std::int64_t UnixNsFromTimestamp(std::uint64_t timestamp);

/// The content of a received body: the whole body in version 1; in version 2 the body without its
/// extended header (whose first field gives its size, >= 12) and without the metadata at its end (the
/// extended header's metadata header size + metadata size). False with `why` when version 2's sizes do
/// not fit in the body, or for another version.
[[nodiscard]] bool MessageContent(const Header& header, std::span<const std::uint8_t> body,
                                  std::span<const std::uint8_t>* content, std::string* why);

/// A message ready for the wire: `head` (header and the body's first bytes, owned) and `tail` (the rest of
/// the body, e.g. a volume's voxels, owned by `keep_alive`, which must outlive every send). Immutable once
/// made, shared by every client's send queue.
struct OutgoingMessage {
  std::string type;
  std::string device_name;
  std::vector<std::uint8_t> head;
  std::span<const std::uint8_t> tail;
  std::shared_ptr<const void> keep_alive;
  std::size_t size() const { return head.size() + tail.size(); }
};

/// A version 1 message of `type` from `device_name` whose body is `body` followed by `tail`; computes
/// the CRC over both.
std::shared_ptr<const OutgoingMessage> MakeMessage(const std::string& type, const std::string& device_name,
                                                   std::uint64_t timestamp, std::vector<std::uint8_t> body,
                                                   std::span<const std::uint8_t> tail = {},
                                                   std::shared_ptr<const void> keep_alive = {});

/// IMAGE scalar types this side sends (OpenIGTLink: 3 = uint8, 5 = uint16).
enum class ScalarType : std::uint8_t { kUint8 = 3, kUint16 = 5 };

/// The IMAGE body's header: one component, the whole image (no sub-volume), RAS.
struct ImageHeader {
  ScalarType scalar_type = ScalarType::kUint8;
  bool little_endian = true;            ///< the voxels' byte order (only matters for uint16)
  std::array<std::uint16_t, 3> size{};  ///< voxels along the image's i (fastest), j, k
  Eigen::Matrix3d directions_ras = Eigen::Matrix3d::Identity();  ///< columns: unit i, j, k axes in RAS
  Eigen::Vector3d spacing_mm = Eigen::Vector3d::Ones();          ///< along i, j, k
  Eigen::Vector3d center_ras_mm = Eigen::Vector3d::Zero();       ///< the image's centre (its "origin")
  /// Bytes of the voxels.
  std::size_t voxel_bytes() const;
};

/// The 72 bytes of an IMAGE body before its voxels.
std::vector<std::uint8_t> PackImageHeader(const ImageHeader& image);
/// Reads an IMAGE body's header; false with `why` for a short body, another version, components or
/// coordinate system, a sub-volume, or fewer voxel bytes than the sizes need.
[[nodiscard]] bool UnpackImageHeader(std::span<const std::uint8_t> content, ImageHeader* image,
                                     std::string* why);

/// The TRANSFORM body: the upper 3 x 4 of `transform` (rotation columns, then translation, mm).
std::vector<std::uint8_t> PackTransform(const Eigen::Matrix4d& transform);
/// Reads a TRANSFORM body (48 bytes); false with `why` for another size.
[[nodiscard]] bool UnpackTransform(std::span<const std::uint8_t> content, Eigen::Matrix4d* transform,
                                   std::string* why);

/// One POINT element.
struct PointElement {
  std::string name;              ///< at most 64 characters
  std::string group = "Target";  ///< at most 32 characters
  std::array<std::uint8_t, 4> rgba{255, 255, 0, 255};
  Eigen::Vector3d p_ras_mm = Eigen::Vector3d::Zero();
  double radius_mm = 0.0;
  std::string owner;  ///< the IMAGE device it belongs to; at most 20 characters
};

/// A POINT body of `points` (136 bytes each).
std::vector<std::uint8_t> PackPoints(const std::vector<PointElement>& points);
/// Reads a POINT body; false with `why` when its size is not a multiple of 136 bytes or a position is
/// not finite.
[[nodiscard]] bool UnpackPoints(std::span<const std::uint8_t> content, std::vector<PointElement>* points,
                                std::string* why);

/// A STRING body (encoding 3, US-ASCII). Precondition: text.size() < 65536 (checked, aborts).
std::vector<std::uint8_t> PackString(const std::string& text);
/// Reads a STRING body; false with `why` when the length field does not match the body.
[[nodiscard]] bool UnpackString(std::span<const std::uint8_t> content, std::string* text, std::string* why);

/// STATUS codes used here (OpenIGTLink STATUS: 1 = OK, 2 = unknown error, 4 = not found, 5 = access
/// denied, 10 = configuration error, 13 = device not ready).
enum class StatusCode : std::uint16_t {
  kOk = 1,
  kUnknownError = 2,
  kNotFound = 4,
  kAccessDenied = 5,
  kConfigurationError = 10,
  kNotReady = 13,
};

/// A STATUS body.
struct Status {
  std::uint16_t code = static_cast<std::uint16_t>(StatusCode::kOk);
  std::int64_t subcode = 0;
  std::string error_name;  ///< at most 20 characters
  std::string message;
};

/// A STATUS body: code, subcode, error name (20 bytes), the message and its NUL.
std::vector<std::uint8_t> PackStatus(const Status& status);
/// Reads a STATUS body; false with `why` when it is shorter than 31 bytes.
[[nodiscard]] bool UnpackStatus(std::span<const std::uint8_t> content, Status* status, std::string* why);

/// Bytes of the POLYDATA body's own header: ten uint32 (points; vertices, lines, polygons and triangle
/// strips, each as a count and a size in bytes; attributes).
constexpr std::size_t kPolyDataHeaderBytes = 40;

/// A POLYDATA body of points and line cells (OpenIGTLink 2.0 POLYDATA, as libOpenIGTLink's
/// igtl_polydata.h lays it out): no vertices, polygons, triangle strips or attributes.
struct PolyData {
  std::vector<Eigen::Vector3d> points_ras_mm;
  /// Each line (a polyline): the indices of its points in points_ras_mm.
  std::vector<std::vector<std::uint32_t>> lines;
};

/// The POLYDATA body: the 40-byte header (NPOINTS, NVERTICES 0, SIZE_VERTICES 0, NLINES, SIZE_LINES,
/// NPOLYGONS 0, SIZE_POLYGONS 0, NTRIANGLE_STRIPS 0, SIZE_TRIANGLE_STRIPS 0, NATTRIBUTES 0), the points as
/// float32 x, y, z, then each line as uint32 N and its N point indices (SIZE_LINES = 4 * sum(1 + N)).
/// Precondition: every index names a point (checked, aborts).
std::vector<std::uint8_t> PackPolyData(const PolyData& poly);

}  // namespace ioct::host::service::igtl
