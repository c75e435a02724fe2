#pragma once
/// @file Reader for numpy .npy arrays and .npz archives (a zip of .npy members, stored or deflate).
/// The zip central directory is parsed here (PKWARE APPNOTE.TXT 6.3: end of central directory record,
/// central directory file headers, zip64 extra field 0x0001, local file headers); deflate members are
/// inflated with zlib and their CRC-32 is checked. .npy: format versions 1.0, 2.0, 3.0 (NEP 1,
/// numpy.lib.format), header keys 'descr', 'fortran_order', 'shape'.
///
/// Frames and units: ReadNeedleVolumeNpz maps the Laves et al. 3DOCT arrays (shape (depth, y, x)) to
/// frame I of volume.h: k = depth, i = x (axis 2), j = y (axis 1); spacing in um from the options.

#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "ioct/host/file_status.h"
#include "ioct/host/volume.h"

namespace ioct::host {

/// Element types read from .npy 'descr': '|u1' (or '<u1'), '<u2', '<f4', '<f8'.
enum class NpyDtype { kUint8, kUint16, kFloat32, kFloat64 };

/// One numpy array: shape, element type, memory order and its little-endian bytes.
struct NpyArray {
  NpyDtype dtype = NpyDtype::kUint8;
  bool fortran_order = false;       ///< true: first index fastest in `bytes`
  std::vector<std::size_t> shape;   ///< empty for a scalar (one element)
  std::vector<std::uint8_t> bytes;  ///< element_count() * element_bytes() bytes
  std::size_t element_count() const;
  std::size_t element_bytes() const;
  /// Element at flat memory position `index` (in the array's own order) as a double.
  /// Precondition: index < element_count() (checked).
  double FlatAt(std::size_t index) const;
  /// Element at the multi-index `index` (one entry per shape dimension), honouring fortran_order.
  /// Precondition: index.size() == shape.size() and each entry in range (checked).
  double At(std::span<const std::size_t> index) const;
};

/// Parses one .npy file image. Returns kFormat for a bad magic, header or short data; kUnsupported for
/// another dtype (e.g. big-endian '>u2') or an object array.
FileStatus ParseNpy(std::span<const std::uint8_t> bytes, NpyArray* array);

/// Reads every .npy member of an .npz archive into `members`, keyed by the member name without
/// ".npy" (e.g. "data", "pos"). Returns kIo, kFormat (bad zip structure, bad CRC, bad npy) or
/// kUnsupported (encryption, a compression method other than stored (0) or deflate (8), multi-disk).
FileStatus ReadNpz(const std::string& path, std::map<std::string, NpyArray>* members);

/// Spacing of the Laves et al. needle volumes (shared/data/README.md: 512 samples over about 3 mm of
/// depth, 64 x 64 A-scans over about 3 mm x 3 mm). Validate() throws std::invalid_argument.
struct NeedleNpzOptions {
  double spacing_x_um = 3000.0 / 64.0;
  double spacing_y_um = 3000.0 / 64.0;
  double spacing_z_um = 3000.0 / 512.0;  ///< optical path length per sample (in air: geometric too)
  std::string volume_member = "data";    ///< uint8 or uint16 array, shape (depth, y, x)
  std::string pose_member = "pos";       ///< float64[6] robot pose, optional in the file
  void Validate() const;
};

/// The robot pose stored with a needle volume: three translations (mm, as recorded) and three
/// rotations (as recorded, degrees in the upstream dataset); absent when the archive has none.
struct NeedleRobotPose {
  bool present = false;
  std::array<double, 6> values{};
};

/// Reads a needle volume .npz into `volume` (reshaped; all B-scans present) and, when the archive has
/// it, the robot pose. Returns the ReadNpz errors, or kFormat when the volume member is missing, not
/// 3-D or not uint8/uint16. Throws std::invalid_argument only on invalid options.
FileStatus ReadNeedleVolumeNpz(const std::string& path, const NeedleNpzOptions& options, Volume* volume,
                               NeedleRobotPose* pose = nullptr);

}  // namespace ioct::host
