#pragma once
/// @file Reader for Heidelberg Engineering Spectralis raw exports (.vol, "HSF-OCT-103"): B-scans as
/// float reflectivity images, the SLO fundus image, and the device's own boundary lines (ILM, BM, outer
/// RNFL) per B-scan.
///
/// Layout (little-endian, as documented by the Heidelberg "VOL file format" export spec and readers
/// such as spectralis-raw-data): a 2048-byte file header (Version char[12] at 0, SizeX int32 at 12,
/// NumBScans at 16, SizeZ at 20, ScaleX double at 24 (mm), Distance double at 32 (mm between B-scans),
/// ScaleZ double at 40 (mm), SizeXSlo int32 at 48, SizeYSlo at 52, ScanPattern at 96, BScanHdrSize
/// at 100); the SLO image (uint8, SizeXSlo x SizeYSlo); then per B-scan a BScanHdrSize-byte header
/// ("HSF-BS-1xx", StartX/StartY/EndX/EndY doubles at 16..40 (mm), NumSeg int32 at 48, OffSeg at 52,
/// Quality float at 56; NumSeg float32[SizeX] boundary lines at OffSeg: 0 = ILM, 1 = BM, 2 = outer
/// RNFL) followed by float32[SizeZ][SizeX] reflectivity in 0..1. Values > 1e30 are invalid.
///
/// Frames and units: image pixel (column x, row z); ScaleX/ScaleZ are the device's physical pixel sizes
/// (Heidelberg scales depth for tissue, so spacing_z_um is geometric, not optical). Boundary lines are
/// row coordinates (pixels, continuous), NaN where the device marked them invalid.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "ioct/host/file_status.h"
#include "ioct/host/volume.h"

namespace ioct::host {

/// The file header fields this reader uses, with lengths converted to um.
struct HeidelbergVolHeader {
  std::string version;  ///< e.g. "HSF-OCT-103"
  int size_x = 0;       ///< A-scans per B-scan
  int bscan_count = 0;
  int size_z = 0;             ///< samples per A-scan
  double spacing_x_um = 0.0;  ///< ScaleX
  double distance_um = 0.0;   ///< Distance between B-scans (0 for a single B-scan)
  double spacing_z_um = 0.0;  ///< ScaleZ
  int slo_width = 0;
  int slo_height = 0;
  int scan_pattern = 0;        ///< device code (1 line, 2 circle, 3 volume, ...)
  int bscan_header_bytes = 0;  ///< BScanHdrSize
};

/// One B-scan with the device's boundary lines.
struct HeidelbergBScan {
  cv::Mat reflectivity;  ///< CV_32F, size_z rows x size_x columns, 0..1; NaN where invalid
  double start_x_um = 0.0, start_y_um = 0.0, end_x_um = 0.0, end_y_um = 0.0;  ///< on the fundus, um
  float quality = 0.0f;
  std::vector<float> ilm_px;   ///< per column, row of the ILM; NaN where invalid or absent
  std::vector<float> bm_px;    ///< per column, row of Bruch's membrane (outer edge of the RPE)
  std::vector<float> rnfl_px;  ///< per column, row of the outer RNFL boundary
};

/// A whole .vol file.
struct HeidelbergVol {
  HeidelbergVolHeader header;
  cv::Mat slo;  ///< CV_8U slo_height x slo_width
  std::vector<HeidelbergBScan> bscans;
};

/// Reads `path`. Returns kIo (cannot read), kFormat (bad magic, header sizes out of range: sizes 1..8192,
/// BScanHdrSize 256..1 MiB, or the file shorter than the header says) or kUnsupported (a version other
/// than HSF-OCT-1xx).
FileStatus ReadHeidelbergVol(const std::string& path, HeidelbergVol* vol);

/// The display scaling of Spectralis raw data: v^0.25, clipped to [0, 1], invalid (NaN) -> 0. CV_32F.
void DisplayScaled(const cv::Mat& reflectivity, cv::Mat* display);

/// The B-scans as a uint8 Volume (round(255 * display value)); i = column, j = B-scan, k = row;
/// spacing x = ScaleX, y = Distance (ScaleX when Distance is 0), z = ScaleZ. All B-scans present.
void VolumeFromHeidelberg(const HeidelbergVol& vol, Volume* volume);

}  // namespace ioct::host
