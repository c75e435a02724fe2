#pragma once
/// @file NRRD (Nearly Raw Raster Data, teem.sourceforge.net/nrrd/format.html) reader and writer for
/// ioct::host::Volume, readable by 3D Slicer.
///
/// Frames and units: the file's axis order is the memory layout of Volume (volume.h): NRRD axis 0 =
/// depth k (fastest), axis 1 = A-scan index i, axis 2 = B-scan index j, i.e. "sizes: Z X Y". Space
/// directions are in millimetres (NRRD and Slicer convention) in "space: left-posterior-superior":
/// axis 0 (k) -> (0, 0, -spacing_z) (depth points inferior, so Slicer shows the A-scans downwards),
/// axis 1 (i) -> (spacing_x, 0, 0), axis 2 (j) -> (0, -spacing_y, 0). This keeps V right-handed.
/// The reader takes each axis' spacing as the norm of its direction (or the "spacings" field) and
/// converts it to micrometres; the depth spacing is an optical path length, as everywhere in V.
/// Lost B-scans travel in the custom key "ioct_lost_bscans:=3 17 42" (blank-separated j, may be empty).

#include <array>
#include <map>
#include <string>
#include <utility>

#include "ioct/host/file_status.h"
#include "ioct/host/volume.h"

namespace ioct::host {

/// Payload encoding of a written NRRD file.
enum class NrrdEncoding { kRaw, kGzip };

/// Options of WriteNrrd. Aggregate with defaults; Validate() throws std::invalid_argument.
struct NrrdWriteOptions {
  NrrdEncoding encoding = NrrdEncoding::kRaw;
  /// zlib level for kGzip. Accepted: 1 (fastest) .. 9 (smallest).
  int gzip_level = 1;
  /// Extra "key:=value" pairs written after ioct_lost_bscans. Keys: non-empty, no ":=" and no newline
  /// in key or value.
  std::map<std::string, std::string> key_values;
  void Validate() const;
};

/// What the header said besides the volume itself.
struct NrrdHeaderInfo {
  /// "space origin" in mm as written (zero when absent).
  std::array<double, 3> space_origin_mm{0.0, 0.0, 0.0};
  /// Per NRRD axis (0 = k, 1 = i, 2 = j), the direction vector in mm (zero vector when only
  /// "spacings" was given).
  std::array<std::array<double, 3>, 3> space_directions_mm{};
  std::string space;     ///< the "space" field, empty when absent
  std::string encoding;  ///< "raw" or "gzip" as read
  /// Every "key:=value" pair of the header, ioct_lost_bscans included.
  std::map<std::string, std::string> key_values;
};

/// Writes `volume` to `path` (a single attached-header .nrrd file) with the header described above,
/// the volume's lost B-scans in "ioct_lost_bscans" and options.key_values. uint16 is written
/// little-endian. Returns kIo when the file cannot be written. Throws only on invalid options.
/// Thread safety: reads `volume` only.
FileStatus WriteNrrd(const std::string& path, const Volume& volume, const NrrdWriteOptions& options = {});

/// Reads a 3-D uint8/uint16 NRRD written by WriteNrrd or by 3D Slicer into `volume` (reshaped).
/// Accepted: magic NRRD0001..NRRD0005; "type" uchar/uint8/unsigned char/uint8_t or
/// ushort/uint16/unsigned short/uint16_t; "dimension: 3"; "sizes"; spacing from "space directions"
/// (mm) or "spacings" (mm); "encoding" raw or gzip/gz; "endian" little or big; "byte skip" (>= 0, or
/// -1 with raw encoding: data are the last bytes of the file); "line skip"; "data file" naming one
/// detached file (relative to the header's folder); comments (#); "space", "space dimension",
/// "space origin", "space units", "kinds", "centerings", "content", "thicknesses", "labels", "units",
/// "measurement frame" (read or ignored). Anything else is kUnsupported with the field's name.
/// "ioct_lost_bscans" marks those B-scans not present. `info` (optional) receives the rest.
/// Returns kIo/kFormat (not well-formed NRRD, or data shorter than the header says)/kUnsupported (the
/// message names the field) with the file and the reason; the volume is unspecified then.
FileStatus ReadNrrd(const std::string& path, Volume* volume, NrrdHeaderInfo* info = nullptr);

}  // namespace ioct::host
