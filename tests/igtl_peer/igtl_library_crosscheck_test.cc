// ioct-hostd's OpenIGTLink encodings (host/service/igtl_messages.h) read by libOpenIGTLink 1.11 (Debian's
// libopenigtlink-dev) with its CRC check, and the library's messages read by ours: two implementations of
// the protocol against each other.

#include <doctest/doctest.h>
#include <igtlImageMessage.h>
#include <igtlMessageHeader.h>
#include <igtlPointMessage.h>
#include <igtlPolyDataMessage.h>
#include <igtlStatusMessage.h>
#include <igtlStringMessage.h>
#include <igtlTransformMessage.h>
#include <igtl_util.h>

#include <cstring>
#include <random>

#include "ioct/host/needle_pose.h"
#include "ioct/host/service/igtl_crc64.h"
#include "ioct/host/service/igtl_messages.h"
#include "ioct/host/service/igtl_volume_image.h"

namespace ioct::host::service::igtl {
namespace {

// Unpacks our `message` into the library's `received` as a receiver would (header, then body, CRC checked).
template <typename Pointer>
bool LibraryUnpacks(const OutgoingMessage& message, Pointer& received) {
  std::vector<std::uint8_t> bytes(message.head);
  bytes.insert(bytes.end(), message.tail.begin(), message.tail.end());
  ::igtl::MessageHeader::Pointer header = ::igtl::MessageHeader::New();
  header->InitPack();
  std::memcpy(header->GetPackPointer(), bytes.data(), kHeaderBytes);
  header->Unpack();
  received->SetMessageHeader(header);
  received->AllocatePack();
  REQUIRE(static_cast<std::size_t>(received->GetPackBodySize()) == bytes.size() - kHeaderBytes);
  std::memcpy(received->GetPackBodyPointer(), bytes.data() + kHeaderBytes, bytes.size() - kHeaderBytes);
  return (received->Unpack(1) & ::igtl::MessageHeader::UNPACK_BODY) != 0;
}

// Our reading of a message the library packed: header, CRC and the content.
std::vector<std::uint8_t> OursUnpacks(::igtl::MessageBase* message, Header* header) {
  const auto* bytes = static_cast<const std::uint8_t*>(message->GetPackPointer());
  *header = UnpackHeader(std::span<const std::uint8_t, kHeaderBytes>(bytes, kHeaderBytes));
  REQUIRE(static_cast<int>(kHeaderBytes + header->body_bytes) == message->GetPackSize());
  std::vector<std::uint8_t> body(bytes + kHeaderBytes, bytes + kHeaderBytes + header->body_bytes);
  CHECK(Crc64(body) == header->crc);
  return body;
}

TEST_CASE("Crc64 equals libOpenIGTLink's crc64 over random bytes") {
  std::mt19937 random(7);
  std::vector<std::uint8_t> bytes(100003);
  for (auto& b : bytes) b = static_cast<std::uint8_t>(random());
  CHECK(Crc64(bytes) == ::crc64(bytes.data(), bytes.size(), 0ULL));
}

TEST_CASE("libOpenIGTLink reads our IMAGE with its CRC check: sizes, spacing, axes and centre") {
  ioct::host::VolumeGeometry g;
  g.ascan_count = 20;
  g.bscan_count = 6;
  g.samples_per_ascan = 32;
  auto volume = std::make_shared<ioct::host::Volume>(g, ioct::host::SampleType::kUint8);
  for (std::size_t n = 0; n < volume->u8().size(); ++n) volume->u8()[n] = static_cast<std::uint8_t>(n);
  const VolumeImage image = MakeVolumeImage(volume, 1);
  const auto message = MakeMessage("IMAGE", "Volume", TimestampFromUnixNs(1797944478000000000LL),
                                   PackImageHeader(image.header), image.voxels, image.keep_alive);
  ::igtl::ImageMessage::Pointer received = ::igtl::ImageMessage::New();
  REQUIRE(LibraryUnpacks(*message, received));
  CHECK(std::string(received->GetDeviceName()) == "Volume");
  CHECK(received->GetScalarType() == ::igtl::ImageMessage::TYPE_UINT8);
  int size[3];
  float spacing[3], origin[3], t[3], s[3], n[3];
  received->GetDimensions(size);
  received->GetSpacing(spacing);
  received->GetOrigin(origin);
  received->GetNormals(t, s, n);
  CHECK(size[0] == 32);
  CHECK(size[1] == 20);
  CHECK(size[2] == 6);
  CHECK(spacing[0] == doctest::Approx(0.0033));
  CHECK(spacing[1] == doctest::Approx(0.0025));
  CHECK(spacing[2] == doctest::Approx(0.025));
  // The library's origin is the image's centre: voxel ((size - 1) / 2) of our geometry.
  const Eigen::Vector3d centre =
      SlicerFromVolumeMm(g.PointFromVoxel({(20 - 1) / 2.0, (6 - 1) / 2.0, (32 - 1) / 2.0}));
  for (int r = 0; r < 3; ++r) CHECK(origin[r] == doctest::Approx(centre[r]).epsilon(1e-6));
  CHECK(t[2] == doctest::Approx(-1.0));  // k: into the eye, inferior in RAS
  CHECK(s[0] == doctest::Approx(-1.0));  // i
  CHECK(n[1] == doctest::Approx(1.0));   // j
  CHECK(std::memcmp(received->GetScalarPointer(), volume->bytes().data(), volume->bytes().size()) == 0);
}

TEST_CASE("libOpenIGTLink reads our TRANSFORM, POINT, STRING and STATUS with their CRC checks") {
  const Eigen::Matrix4d X_SN =
      NeedleTipToVolume(ioct::host::RotationVNFromAngles(0.5, 0.2), Eigen::Vector3d(1200.0, 900.0, 1500.0));
  ::igtl::TransformMessage::Pointer transform = ::igtl::TransformMessage::New();
  REQUIRE(LibraryUnpacks(*MakeMessage("TRANSFORM", "NeedleTipToVolume", 0, PackTransform(X_SN)), transform));
  ::igtl::Matrix4x4 matrix;
  transform->GetMatrix(matrix);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) CHECK(matrix[r][c] == doctest::Approx(X_SN(r, c)).epsilon(1e-6));

  PointElement point;
  point.name = "Target";
  point.p_ras_mm = {-1.5, 0.75, -2.25};
  point.owner = "Volume";
  ::igtl::PointMessage::Pointer points = ::igtl::PointMessage::New();
  REQUIRE(LibraryUnpacks(*MakeMessage("POINT", "Target", 0, PackPoints({point})), points));
  REQUIRE(points->GetNumberOfPointElement() == 1);
  ::igtl::PointElement::Pointer element;
  points->GetPointElement(0, element);
  float position[3];
  element->GetPosition(position);
  CHECK(std::string(element->GetName()) == "Target");
  CHECK(std::string(element->GetOwner()) == "Volume");
  CHECK(position[2] == doctest::Approx(-2.25));

  ::igtl::StringMessage::Pointer text = ::igtl::StringMessage::New();
  REQUIRE(LibraryUnpacks(*MakeMessage("STRING", "WorkflowState", 0, PackString("wait_for_target")), text));
  CHECK(std::string(text->GetString()) == "wait_for_target");

  Status status;
  status.code = 4;
  status.subcode = 9;
  status.error_name = "needle_not_found";
  status.message = "volume 9: needle_not_found";
  ::igtl::StatusMessage::Pointer received = ::igtl::StatusMessage::New();
  REQUIRE(LibraryUnpacks(*MakeMessage("STATUS", "NeedlePose", 0, PackStatus(status)), received));
  CHECK(received->GetCode() == 4);
  CHECK(received->GetSubCode() == 9);
  CHECK(std::string(received->GetErrorName()) == "needle_not_found");
  CHECK(std::string(received->GetStatusString()) == "volume 9: needle_not_found");
}

TEST_CASE("Our decoder reads libOpenIGTLink's POINT (a Slicer Markups point) and STRING") {
  ::igtl::PointMessage::Pointer points = ::igtl::PointMessage::New();
  points->SetDeviceName("Target");
  ::igtl::PointElement::Pointer element = ::igtl::PointElement::New();
  element->SetName("Target");
  element->SetGroupName("Fiducial");
  element->SetPosition(-1.25f, 1.0f, -1.5f);
  points->AddPointElement(element);
  points->Pack();
  Header header;
  const auto body = OursUnpacks(points.GetPointer(), &header);
  CHECK(header.type == "POINT");
  CHECK(header.device_name == "Target");
  std::vector<PointElement> decoded;
  std::string why;
  REQUIRE(UnpackPoints(body, &decoded, &why));
  REQUIRE(decoded.size() == 1);
  CHECK(decoded[0].name == "Target");
  CHECK(decoded[0].p_ras_mm.isApprox(Eigen::Vector3d(-1.25, 1.0, -1.5)));

  ::igtl::StringMessage::Pointer text = ::igtl::StringMessage::New();
  text->SetDeviceName("Command");
  text->SetString("abort from Slicer");
  text->Pack();
  const auto string_body = OursUnpacks(text.GetPointer(), &header);
  std::string decoded_text;
  REQUIRE(UnpackString(string_body, &decoded_text, &why));
  CHECK(decoded_text == "abort from Slicer");
}

TEST_CASE("libOpenIGTLink reads our POLYDATA polyline (the Plan) with its CRC check, and an empty one") {
  PolyData poly;
  poly.points_ras_mm = {{-1.0, 1.0, -0.5}, {-1.1, 1.2, -0.6}, {-1.15, 1.4, -0.9}};
  poly.lines = {{0, 1, 2}};
  ::igtl::PolyDataMessage::Pointer received = ::igtl::PolyDataMessage::New();
  REQUIRE(LibraryUnpacks(*MakeMessage("POLYDATA", "Plan", 0, PackPolyData(poly)), received));
  CHECK(std::string(received->GetDeviceName()) == "Plan");
  REQUIRE(received->GetPoints() != nullptr);
  REQUIRE(received->GetPoints()->GetNumberOfPoints() == 3);
  for (unsigned int n = 0; n < 3; ++n) {
    float p[3];
    received->GetPoints()->GetPoint(n, p);
    for (int axis = 0; axis < 3; ++axis) CHECK(p[axis] == doctest::Approx(poly.points_ras_mm[n][axis]));
  }
  REQUIRE(received->GetLines() != nullptr);
  REQUIRE(received->GetLines()->GetNumberOfCells() == 1);
  std::list<igtlUint32> line;
  received->GetLines()->GetCell(0, line);
  CHECK(std::vector<igtlUint32>(line.begin(), line.end()) == std::vector<igtlUint32>{0, 1, 2});
  CHECK((received->GetVertices() == nullptr || received->GetVertices()->GetNumberOfCells() == 0));
  CHECK((received->GetPolygons() == nullptr || received->GetPolygons()->GetNumberOfCells() == 0));
  CHECK(received->GetNumberOfAttributes() == 0);

  ::igtl::PolyDataMessage::Pointer empty = ::igtl::PolyDataMessage::New();
  REQUIRE(LibraryUnpacks(*MakeMessage("POLYDATA", "Plan", 0, PackPolyData({})), empty));
  CHECK((empty->GetPoints() == nullptr || empty->GetPoints()->GetNumberOfPoints() == 0));
}

}  // namespace
}  // namespace ioct::host::service::igtl
