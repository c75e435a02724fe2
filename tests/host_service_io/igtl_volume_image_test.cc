#include "ioct/host/service/igtl_volume_image.h"

#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "ioct/host/needle_pose.h"
#include "ioct/host/nrrd_io.h"

namespace ioct::host::service::igtl {
namespace {

std::shared_ptr<ioct::host::Volume> SmallVolume() {
  ioct::host::VolumeGeometry g;
  g.ascan_count = 6;
  g.bscan_count = 4;
  g.samples_per_ascan = 8;
  auto volume = std::make_shared<ioct::host::Volume>(g, ioct::host::SampleType::kUint8);
  auto samples = volume->u8();
  for (std::size_t n = 0; n < samples.size(); ++n) samples[n] = static_cast<std::uint8_t>(n % 251);
  return volume;
}

// The NRRD writer's geometry as a reader of its file sees it: the space directions of axes 0, 1, 2 (LPS, mm)
// and the origin (0, 0, 0).
Eigen::Matrix3d NrrdSpaceDirectionsLps(const ioct::host::Volume& volume) {
  const std::string path = (std::filesystem::temp_directory_path() / "igtl_volume_image_test.nrrd").string();
  REQUIRE(ioct::host::WriteNrrd(path, volume).ok());
  std::ifstream in(path, std::ios::binary);
  std::string line;
  Eigen::Matrix3d directions = Eigen::Matrix3d::Zero();
  while (std::getline(in, line) && !line.empty()) {
    if (line.rfind("space:", 0) == 0) REQUIRE(line == "space: left-posterior-superior");
    if (line.rfind("space origin:", 0) == 0) REQUIRE(line == "space origin: (0,0,0)");
    if (line.rfind("space directions:", 0) != 0) continue;
    const std::regex vector(R"(\(([^,]+),([^,]+),([^)]+)\))");
    int axis = 0;
    for (auto it = std::sregex_iterator(line.begin(), line.end(), vector); it != std::sregex_iterator();
         ++it, ++axis)
      for (int row = 0; row < 3; ++row) directions(row, axis) = std::stod((*it)[row + 1]);
    REQUIRE(axis == 3);
  }
  std::filesystem::remove(path);
  return directions;
}

TEST_CASE("The IMAGE of a volume puts every voxel where the NRRD writer's file puts it, in RAS") {
  const auto volume = SmallVolume();
  const Eigen::Matrix3d lps = NrrdSpaceDirectionsLps(*volume);
  const Eigen::Matrix3d ras_from_lps = Eigen::Vector3d(-1, -1, 1).asDiagonal();
  const VolumeImage image = MakeVolumeImage(volume, 1);
  CHECK(image.header.size == std::array<std::uint16_t, 3>{8, 6, 4});
  CHECK(image.voxels.data() == volume->bytes().data());  // no copy
  for (int k = 0; k < 8; k += 7)
    for (int i = 0; i < 6; i += 5)
      for (int j = 0; j < 4; j += 3) {
        CAPTURE(i);
        CAPTURE(j);
        CAPTURE(k);
        // NRRD axes: 0 = k, 1 = i, 2 = j; the IMAGE's the same.
        const Eigen::Vector3d nrrd_ras = ras_from_lps * lps * Eigen::Vector3d(k, i, j);
        CHECK((SlicerFromImageVoxelMm(image.header, Eigen::Vector3d(k, i, j)) - nrrd_ras).norm() < 1e-9);
        const Eigen::Vector3d p_V_um = volume->geometry().PointFromVoxel({double(i), double(j), double(k)});
        CHECK((SlicerFromVolumeMm(p_V_um) - nrrd_ras).norm() < 1e-9);
        CHECK((VolumeFromSlicerUm(nrrd_ras) - p_V_um).norm() < 1e-9);
        // The voxel in the IMAGE's memory (i fastest = k) is the volume's sample.
        const std::size_t offset = (static_cast<std::size_t>(j) * 6 + i) * 8 + k;
        CHECK(image.voxels[offset] == volume->u8()[volume->geometry().ascan_offset(i, j) + k]);
      }
  CHECK(image.header.directions_ras.determinant() == doctest::Approx(1.0));
}

TEST_CASE("A downsampled IMAGE holds block means placed at the blocks' centres") {
  const auto volume = SmallVolume();
  const VolumeImage image = MakeVolumeImage(volume, 2);
  CHECK(image.header.size == std::array<std::uint16_t, 3>{4, 3, 2});
  CHECK(image.voxels.size() == 4 * 3 * 2);
  CHECK(image.header.spacing_mm.isApprox(Eigen::Vector3d(0.0066, 0.005, 0.05), 1e-12));
  // Output voxel (1, 2, 1) = mean of k 2..3, i 4..5, j 2..3, at their centre (k 2.5, i 4.5, j 2.5).
  double sum = 0.0;
  for (int j = 2; j < 4; ++j)
    for (int i = 4; i < 6; ++i)
      for (int k = 2; k < 4; ++k) sum += volume->u8()[volume->geometry().ascan_offset(i, j) + k];
  CHECK(image.voxels[(1 * 3 + 2) * 4 + 1] == static_cast<std::uint8_t>(std::lround(sum / 8.0)));
  const Eigen::Vector3d centre_um = volume->geometry().PointFromVoxel({4.5, 2.5, 2.5});
  CHECK((SlicerFromImageVoxelMm(image.header, Eigen::Vector3d(1, 2, 1)) - SlicerFromVolumeMm(centre_um))
            .norm() < 1e-9);
  CHECK_THROWS_WITH_AS(MakeVolumeImage(volume, 5), doctest::Contains("accepted: 1 to 65535 voxels"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(MakeVolumeImage(volume, 0), doctest::Contains("accepted: an integer in [1, 16]"),
                       std::invalid_argument);
}

TEST_CASE(
    "NeedleTipToVolume maps the tip frame's origin to the tip and x_N to the needle's direction, in RAS") {
  const double theta_z = 0.4, theta_y = 0.2;
  const Eigen::Matrix3d R_VN = ioct::host::RotationVNFromAngles(theta_z, theta_y);
  const Eigen::Vector3d p_VN_um(1200.0, 900.0, 1500.0);
  const Eigen::Matrix4d X_SN = NeedleTipToVolume(R_VN, p_VN_um);
  CHECK((X_SN.topRightCorner<3, 1>() - SlicerFromVolumeMm(p_VN_um)).norm() < 1e-12);
  const Eigen::Vector3d d_V(std::cos(theta_y) * std::sin(theta_z), std::cos(theta_y) * std::cos(theta_z),
                            std::sin(theta_y));
  const Eigen::Vector3d ahead_S = (X_SN * Eigen::Vector4d(1.0, 0.0, 0.0, 1.0)).head<3>();  // 1 mm along x_N
  CHECK((ahead_S - SlicerFromVolumeMm(p_VN_um + 1000.0 * d_V)).norm() < 1e-9);
  CHECK(X_SN.topLeftCorner<3, 3>().determinant() == doctest::Approx(1.0));
}

}  // namespace
}  // namespace ioct::host::service::igtl
