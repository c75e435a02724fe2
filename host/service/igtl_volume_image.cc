#include "ioct/host/service/igtl_volume_image.h"

#include <stdexcept>
#include <vector>

namespace ioct::host::service::igtl {
namespace {

// diag(-1, 1, -1): the axes of V in S (and back: it is its own inverse).
const Eigen::Matrix3d kR_SV = Eigen::Vector3d(-1.0, 1.0, -1.0).asDiagonal();

template <typename Sample>
std::vector<std::uint8_t> Downsample(const ioct::host::Volume& volume, int factor,
                                     const std::array<int, 3>& out_size) {
  const ioct::host::VolumeGeometry& g = volume.geometry();
  const auto* in = reinterpret_cast<const Sample*>(volume.bytes().data());
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(out_size[0]) * out_size[1] * out_size[2] *
                                  sizeof(Sample));
  auto* out = reinterpret_cast<Sample*>(bytes.data());
  std::vector<std::uint64_t> sums(out_size[0]);
  const std::uint64_t block = static_cast<std::uint64_t>(factor) * factor * factor;
  for (int oj = 0; oj < out_size[2]; ++oj) {
    for (int oi = 0; oi < out_size[1]; ++oi) {
      std::fill(sums.begin(), sums.end(), 0);
      for (int j = oj * factor; j < (oj + 1) * factor; ++j)
        for (int i = oi * factor; i < (oi + 1) * factor; ++i) {
          const Sample* ascan = in + g.ascan_offset(i, j);
          for (int ok = 0; ok < out_size[0]; ++ok)
            for (int k = ok * factor; k < (ok + 1) * factor; ++k) sums[ok] += ascan[k];
        }
      Sample* target = out + (static_cast<std::size_t>(oj) * out_size[1] + oi) * out_size[0];
      for (int ok = 0; ok < out_size[0]; ++ok)
        target[ok] = static_cast<Sample>((sums[ok] + block / 2) / block);
    }
  }
  return bytes;
}

}  // namespace

Eigen::Vector3d SlicerFromVolumeMm(const Eigen::Vector3d& p_V_um) { return kR_SV * p_V_um / 1000.0; }

Eigen::Vector3d VolumeFromSlicerUm(const Eigen::Vector3d& p_S_mm) { return kR_SV * p_S_mm * 1000.0; }

Eigen::Matrix4d NeedleTipToVolume(const Eigen::Matrix3d& R_VN, const Eigen::Vector3d& p_VN_um) {
  Eigen::Matrix4d X_SN = Eigen::Matrix4d::Identity();
  X_SN.topLeftCorner<3, 3>() = kR_SV * R_VN;
  X_SN.topRightCorner<3, 1>() = SlicerFromVolumeMm(p_VN_um);
  return X_SN;
}

Eigen::Matrix4d RobotToVolume(const Eigen::Isometry3d& X_GR) {
  Eigen::Matrix4d X_SR = Eigen::Matrix4d::Identity();
  X_SR.topLeftCorner<3, 3>() = kR_SV * X_GR.linear();
  X_SR.topRightCorner<3, 1>() = SlicerFromVolumeMm(X_GR.translation());  // p_R = 0 -> um -> mm
  return X_SR;
}

VolumeImage MakeVolumeImage(std::shared_ptr<const ioct::host::Volume> volume, int factor) {
  const ioct::host::VolumeGeometry& g = volume->geometry();
  // IMAGE axes in memory order: k (depth), i (A-scan), j (B-scan).
  const std::array<int, 3> in_size{g.samples_per_ascan, g.ascan_count, g.bscan_count};
  const Eigen::Vector3d in_spacing_um(g.spacing_z_um, g.spacing_x_um, g.spacing_y_um);
  if (factor < 1 || factor > 16)
    throw std::invalid_argument("MakeVolumeImage: downsampling factor " + std::to_string(factor) +
                                "; accepted: an integer in [1, 16]");
  std::array<int, 3> out_size{};
  for (int axis = 0; axis < 3; ++axis) {
    out_size[axis] = in_size[axis] / factor;
    if (out_size[axis] < 1 || out_size[axis] > 65535)
      throw std::invalid_argument("MakeVolumeImage: axis of " + std::to_string(in_size[axis]) +
                                  " voxels downsampled by " + std::to_string(factor) +
                                  "; accepted: 1 to 65535 voxels after downsampling");
  }
  VolumeImage image;
  ImageHeader& header = image.header;
  header.scalar_type =
      volume->sample_type() == ioct::host::SampleType::kUint8 ? ScalarType::kUint8 : ScalarType::kUint16;
  header.little_endian = true;  // volume.h: uint16 samples are little-endian
  for (int axis = 0; axis < 3; ++axis) header.size[axis] = static_cast<std::uint16_t>(out_size[axis]);
  // The V axes of k, i, j, in S.
  header.directions_ras.col(0) = kR_SV * Eigen::Vector3d::UnitZ();
  header.directions_ras.col(1) = kR_SV * Eigen::Vector3d::UnitX();
  header.directions_ras.col(2) = kR_SV * Eigen::Vector3d::UnitY();
  header.spacing_mm = in_spacing_um * factor / 1000.0;
  // Output voxel m sits at input index factor * m + (factor - 1) / 2; the centre of output voxels
  // 0 .. n - 1 at (n - 1) / 2.
  Eigen::Vector3d center_index;
  for (int axis = 0; axis < 3; ++axis)
    center_index[axis] = factor * (out_size[axis] - 1) / 2.0 + (factor - 1) / 2.0;
  header.center_ras_mm = header.directions_ras * (in_spacing_um.cwiseProduct(center_index) / 1000.0);
  if (factor == 1) {
    image.voxels = volume->bytes();
    image.keep_alive = std::move(volume);
    return image;
  }
  auto bytes =
      std::make_shared<std::vector<std::uint8_t>>(volume->sample_type() == ioct::host::SampleType::kUint8
                                                      ? Downsample<std::uint8_t>(*volume, factor, out_size)
                                                      : Downsample<std::uint16_t>(*volume, factor, out_size));
  image.voxels = *bytes;
  image.keep_alive = std::move(bytes);
  return image;
}

Eigen::Vector3d SlicerFromImageVoxelMm(const ImageHeader& image, const Eigen::Vector3d& ijk) {
  Eigen::Vector3d offset_index;
  for (int axis = 0; axis < 3; ++axis) offset_index[axis] = ijk[axis] - (image.size[axis] - 1) / 2.0;
  return image.center_ras_mm + image.directions_ras * image.spacing_mm.cwiseProduct(offset_index);
}

}  // namespace ioct::host::service::igtl
