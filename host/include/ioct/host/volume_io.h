#pragma once
/// @file Reads a volume file by its extension: .nrrd/.nhdr (nrrd_io.h, ours and 3D Slicer's), .npz (the
/// Laves et al. needle volumes, npz_reader.h) and .vol (Heidelberg Spectralis, heidelberg_vol_reader.h,
/// converted to uint8 with the display scaling).
///
/// Frames and units: the Volume's (volume.h). .npz carries no spacing: it comes from the options.

#include <string>

#include "ioct/host/file_status.h"
#include "ioct/host/heidelberg_vol_reader.h"
#include "ioct/host/npz_reader.h"
#include "ioct/host/volume.h"

namespace ioct::host {

/// File formats ReadVolumeFile knows.
enum class VolumeFormat { kNrrd, kNpz, kHeidelbergVol };

/// Stable text: "nrrd", "npz", "vol".
const char* VolumeFormatName(VolumeFormat format);

/// The format for `path`'s extension (case-insensitive); false when it is none of .nrrd, .nhdr, .npz,
/// .vol.
[[nodiscard]] bool VolumeFormatFromPath(const std::string& path, VolumeFormat* format);

/// Options of ReadVolumeFile.
struct VolumeReadOptions {
  NeedleNpzOptions npz;  ///< spacing and member names for .npz
  void Validate() const { npz.Validate(); }
};

/// What else the file held.
struct VolumeFileInfo {
  VolumeFormat format = VolumeFormat::kNrrd;
  NeedleRobotPose robot_pose;  ///< .npz only
  HeidelbergVol heidelberg;    ///< .vol only: the raw B-scans and the device's boundary lines
};

/// Reads `path` into `volume` (reshaped). Returns kUnsupported for an unknown extension (naming the
/// accepted ones) and the readers' errors otherwise. Throws only on invalid options.
FileStatus ReadVolumeFile(const std::string& path, const VolumeReadOptions& options, Volume* volume,
                          VolumeFileInfo* info = nullptr);

}  // namespace ioct::host
