#include "ioct/host/volume_io.h"

#include <algorithm>
#include <cctype>
#include <filesystem>

#include "ioct/host/nrrd_io.h"

namespace ioct::host {

const char* VolumeFormatName(VolumeFormat format) {
  switch (format) {
    case VolumeFormat::kNrrd:
      return "nrrd";
    case VolumeFormat::kNpz:
      return "npz";
    case VolumeFormat::kHeidelbergVol:
      return "vol";
  }
  return "unknown";
}

bool VolumeFormatFromPath(const std::string& path, VolumeFormat* format) {
  std::string extension = std::filesystem::path(path).extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (extension == ".nrrd" || extension == ".nhdr") {
    *format = VolumeFormat::kNrrd;
  } else if (extension == ".npz") {
    *format = VolumeFormat::kNpz;
  } else if (extension == ".vol") {
    *format = VolumeFormat::kHeidelbergVol;
  } else {
    return false;
  }
  return true;
}

FileStatus ReadVolumeFile(const std::string& path, const VolumeReadOptions& options, Volume* volume,
                          VolumeFileInfo* info) {
  options.Validate();
  VolumeFileInfo local;
  VolumeFileInfo& out = info != nullptr ? *info : local;
  if (!VolumeFormatFromPath(path, &out.format)) {
    return {FileCode::kUnsupported, path + ": unknown extension; accepted: .nrrd, .nhdr, .npz, .vol"};
  }
  switch (out.format) {
    case VolumeFormat::kNrrd:
      return ReadNrrd(path, volume);
    case VolumeFormat::kNpz:
      return ReadNeedleVolumeNpz(path, options.npz, volume, &out.robot_pose);
    case VolumeFormat::kHeidelbergVol: {
      if (FileStatus status = ReadHeidelbergVol(path, &out.heidelberg); !status.ok()) return status;
      VolumeFromHeidelberg(out.heidelberg, volume);
      return FileStatus::Ok();
    }
  }
  return {FileCode::kUnsupported, path + ": unknown format"};
}

}  // namespace ioct::host
