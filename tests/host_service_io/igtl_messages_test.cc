#include "ioct/host/service/igtl_messages.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "ioct/host/service/igtl_crc64.h"

namespace ioct::host::service::igtl {
namespace {

std::uint64_t BigEndian(const std::uint8_t* p, int bytes) {
  std::uint64_t value = 0;
  for (int n = 0; n < bytes; ++n) value = (value << 8) | p[n];
  return value;
}

TEST_CASE(
    "PackHeader writes the 58-byte header big-endian at the protocol's offsets, and UnpackHeader reads it") {
  Header header;
  header.type = "TRANSFORM";
  header.device_name = "NeedleTipToVolume";
  header.timestamp = 0x0102030405060708ULL;
  header.body_bytes = 48;
  header.crc = 0xA1B2C3D4E5F60718ULL;
  const auto bytes = PackHeader(header);
  CHECK(BigEndian(&bytes[0], 2) == 1);
  CHECK(std::string(reinterpret_cast<const char*>(&bytes[2])) == "TRANSFORM");
  CHECK(bytes[2 + 11] == 0);
  CHECK(std::string(reinterpret_cast<const char*>(&bytes[14])) == "NeedleTipToVolume");
  CHECK(BigEndian(&bytes[34], 8) == header.timestamp);
  CHECK(BigEndian(&bytes[42], 8) == 48);
  CHECK(BigEndian(&bytes[50], 8) == header.crc);
  const Header back = UnpackHeader(bytes);
  CHECK(back.version == 1);
  CHECK(back.type == "TRANSFORM");
  CHECK(back.device_name == "NeedleTipToVolume");
  CHECK(back.timestamp == header.timestamp);
  CHECK(back.body_bytes == 48);
  CHECK(back.crc == header.crc);
}

TEST_CASE("A 20-character device name fills its field without a NUL and reads back whole") {
  Header header;
  header.type = "STRING";
  header.device_name = "ABCDEFGHIJKLMNOPQRST";
  CHECK(UnpackHeader(PackHeader(header)).device_name == "ABCDEFGHIJKLMNOPQRST");
}

TEST_CASE("Timestamps are seconds and 2^-32 fractions since 1970, to within a nanosecond") {
  const std::int64_t unix_ns = 1797944478026850750LL;
  const std::uint64_t timestamp = TimestampFromUnixNs(unix_ns);
  CHECK((timestamp >> 32) == 1797944478ULL);
  CHECK(std::llabs(UnixNsFromTimestamp(timestamp) - unix_ns) <= 1);
}

TEST_CASE("MakeMessage puts the body's CRC-64 and size in the header") {
  const std::vector<std::uint8_t> tail{9, 8, 7};
  const auto message = MakeMessage("IMAGE", "Volume", 5, {1, 2, 3}, tail);
  REQUIRE(message->head.size() == kHeaderBytes + 3);
  const Header header =
      UnpackHeader(std::span<const std::uint8_t, kHeaderBytes>(message->head.data(), kHeaderBytes));
  CHECK(header.body_bytes == 6);
  const std::vector<std::uint8_t> body{1, 2, 3, 9, 8, 7};
  CHECK(header.crc == Crc64(body));
  CHECK(message->size() == kHeaderBytes + 6);
}

TEST_CASE(
    "MessageContent skips a version 2 extended header and metadata, and refuses sizes that do not fit") {
  // Extended header: size 12, metadata header 10 bytes, metadata 5 bytes, message id 77.
  std::vector<std::uint8_t> body{0, 12, 0, 10, 0, 0, 0, 5, 0, 0, 0, 77};
  const std::vector<std::uint8_t> content{'h', 'e', 'l', 'l', 'o'};
  body.insert(body.end(), content.begin(), content.end());
  body.insert(body.end(), 15, 0xEE);  // metadata header and metadata
  Header header;
  header.version = 2;
  std::span<const std::uint8_t> got;
  std::string why;
  REQUIRE(MessageContent(header, body, &got, &why));
  CHECK(std::vector<std::uint8_t>(got.begin(), got.end()) == content);
  header.version = 1;
  REQUIRE(MessageContent(header, body, &got, &why));
  CHECK(got.size() == body.size());
  header.version = 2;
  body[7] = 200;  // metadata larger than the body
  CHECK_FALSE(MessageContent(header, body, &got, &why));
  CHECK(why.find("do not fit") != std::string::npos);
  CHECK_FALSE(MessageContent(header, std::vector<std::uint8_t>(5), &got, &why));
  header.version = 3;
  CHECK_FALSE(MessageContent(header, body, &got, &why));
  CHECK(why.find("accepted: 1 or 2") != std::string::npos);
}

TEST_CASE("IMAGE, TRANSFORM, POINT, STRING and STATUS bodies read back as written") {
  ImageHeader image;
  image.scalar_type = ScalarType::kUint16;
  image.size = {4, 3, 2};
  image.directions_ras.col(0) = Eigen::Vector3d(0, 0, -1);
  image.directions_ras.col(1) = Eigen::Vector3d(-1, 0, 0);
  image.directions_ras.col(2) = Eigen::Vector3d(0, 1, 0);
  image.spacing_mm = {0.0033, 0.0025, 0.025};
  image.center_ras_mm = {-1.25, 1.2, -1.7};
  std::vector<std::uint8_t> body = PackImageHeader(image);
  CHECK(body.size() == kImageHeaderBytes);
  body.resize(body.size() + image.voxel_bytes());
  ImageHeader back;
  std::string why;
  REQUIRE(UnpackImageHeader(body, &back, &why));
  CHECK(back.scalar_type == ScalarType::kUint16);
  CHECK(back.size == image.size);
  CHECK(back.directions_ras.isApprox(image.directions_ras, 1e-6));
  CHECK(back.spacing_mm.isApprox(image.spacing_mm, 1e-6));
  CHECK(back.center_ras_mm.isApprox(image.center_ras_mm, 1e-6));
  body.pop_back();
  CHECK_FALSE(UnpackImageHeader(body, &back, &why));

  Eigen::Matrix4d transform = Eigen::Matrix4d::Identity();
  transform.topLeftCorner<3, 3>() << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  transform.topRightCorner<3, 1>() << 1.5, -2.25, 3.0;
  const auto packed = PackTransform(transform);
  CHECK(packed.size() == 48);
  // R11 R21 R31 first: column-major rotation, then the translation.
  CHECK(std::bit_cast<float>(static_cast<std::uint32_t>(BigEndian(&packed[4], 4))) == 1.0f);
  Eigen::Matrix4d transform_back;
  REQUIRE(UnpackTransform(packed, &transform_back, &why));
  CHECK(transform_back.isApprox(transform, 1e-6));
  CHECK_FALSE(UnpackTransform(std::vector<std::uint8_t>(47), &transform_back, &why));

  PointElement point;
  point.name = "Target";
  point.p_ras_mm = {-1.0, 0.5, -2.0};
  point.radius_mm = 0.1;
  point.owner = "Volume";
  const auto points_body = PackPoints({point, point});
  CHECK(points_body.size() == 2 * kPointElementBytes);
  std::vector<PointElement> points;
  REQUIRE(UnpackPoints(points_body, &points, &why));
  REQUIRE(points.size() == 2);
  CHECK(points[1].name == "Target");
  CHECK(points[1].owner == "Volume");
  CHECK(points[1].p_ras_mm.isApprox(point.p_ras_mm, 1e-6));
  CHECK_FALSE(UnpackPoints(std::vector<std::uint8_t>(135), &points, &why));

  std::string text;
  REQUIRE(UnpackString(PackString("abort from Slicer"), &text, &why));
  CHECK(text == "abort from Slicer");
  auto bad_string = PackString("abc");
  bad_string.push_back('d');
  CHECK_FALSE(UnpackString(bad_string, &text, &why));

  Status status;
  status.code = static_cast<std::uint16_t>(StatusCode::kNotReady);
  status.subcode = 42;
  status.error_name = "REFUSED";
  status.message = "no target can be picked";
  Status status_back;
  REQUIRE(UnpackStatus(PackStatus(status), &status_back, &why));
  CHECK(status_back.code == 13);
  CHECK(status_back.subcode == 42);
  CHECK(status_back.error_name == "REFUSED");
  CHECK(status_back.message == "no target can be picked");
}

std::vector<std::uint8_t> BigEndianWords(const std::vector<std::uint32_t>& words) {
  std::vector<std::uint8_t> bytes;
  for (std::uint32_t word : words)
    for (int shift = 24; shift >= 0; shift -= 8) bytes.push_back(static_cast<std::uint8_t>(word >> shift));
  return bytes;
}

TEST_CASE("PackPolyData writes the 40-byte header, float32 points and the line cells as hand-computed") {
  PolyData poly;
  poly.points_ras_mm = {{1.0, 2.0, -0.5}, {0.0, 0.25, 3.0}};
  poly.lines = {{0, 1}};
  const std::vector<std::uint8_t> body = PackPolyData(poly);
  // NPOINTS 2; NVERTICES, SIZE_VERTICES 0; NLINES 1, SIZE_LINES 12 (4 * (1 + 2)); NPOLYGONS, SIZE_POLYGONS,
  // NTRIANGLE_STRIPS, SIZE_TRIANGLE_STRIPS, NATTRIBUTES 0; the points (IEEE 754 single, big-endian); the
  // line: N = 2, indices 0 and 1.
  const std::vector<std::uint8_t> expected =
      BigEndianWords({0x00000002, 0x00000000, 0x00000000, 0x00000001, 0x0000000C,  // header (1)
                      0x00000000, 0x00000000, 0x00000000, 0x00000000, 0x00000000,  // header (2)
                      0x3F800000, 0x40000000, 0xBF000000,                          // (1, 2, -0.5)
                      0x00000000, 0x3E800000, 0x40400000,                          // (0, 0.25, 3)
                      0x00000002, 0x00000000, 0x00000001});                        // the line
  CHECK(body == expected);
  CHECK(body.size() == kPolyDataHeaderBytes + 2 * 12 + 12);
  // The message: header fields, and the CRC-64 of the body as tests/igtl_peer/igtl_client.py (written
  // from the protocol description, bit-serial table) computes it.
  const auto message = MakeMessage("POLYDATA", "Plan", 0x0102030405060708ULL, body);
  REQUIRE(message->head.size() == kHeaderBytes + body.size());
  CHECK(BigEndian(&message->head[0], 2) == 1);
  CHECK(std::string(reinterpret_cast<const char*>(&message->head[2]), 8) == "POLYDATA");
  CHECK(std::all_of(&message->head[10], &message->head[14], [](std::uint8_t b) { return b == 0; }));
  CHECK(std::string(reinterpret_cast<const char*>(&message->head[14])) == "Plan");
  CHECK(BigEndian(&message->head[34], 8) == 0x0102030405060708ULL);
  CHECK(BigEndian(&message->head[42], 8) == 76);
  CHECK(BigEndian(&message->head[50], 8) == 0xF2F10093F2415ECEULL);
  CHECK(Crc64(body) == 0xF2F10093F2415ECEULL);
  CHECK(std::equal(body.begin(), body.end(), message->head.begin() + kHeaderBytes));
}

TEST_CASE("PackPolyData of nothing is the header alone, all counts zero") {
  const std::vector<std::uint8_t> body = PackPolyData({});
  CHECK(body == std::vector<std::uint8_t>(kPolyDataHeaderBytes, 0));
}

}  // namespace
}  // namespace ioct::host::service::igtl
