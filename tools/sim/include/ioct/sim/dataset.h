#pragma once
/// @file Exports training pairs for the two networks (DESIGN.md steps 3 and 5) from rendered volumes:
///  - the axial projection (host/axial_projection.h: mean over depth, X columns x Y rows, lost B-scans
///    left at 0 as a streamed volume has them) as a 16-bit PNG (value = mean sample * 256) and the
///    needle footprint mask PNG (0 background, 1 needle);
///  - the needle-aligned virtual B-scan (host/virtual_bscan.h: the vertical plane through the TRUE
///    needle line in XY, columns every spacing_x_um along the line, rows = the volume's depth samples,
///    linear interpolation between adjacent A-scans and B-scans) as an 8-bit PNG and its label PNG
///    (0 background, 1 needle, 2 ILM band = the top kIlmBandPixels rows of the retina below the ILM,
///    3 RPE = the RPE layer; tissue hidden under a metal needle is left 0);
///  - sample_NNNNN.json: scene kind, seed, spacing, lost B-scans, tip pixel in both images, ILM/RPE
///    row per virtual B-scan column (null where absent or hidden), angles.
/// Files: DIR/projection/NNNNN.png, DIR/projection_mask/NNNNN.png, DIR/bscan/NNNNN.png,
/// DIR/bscan_label/NNNNN.png, DIR/meta/NNNNN.json and DIR/dataset.json (the options and counts).

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "ioct/host/volume.h"
#include "ioct/sim/scene_parameters.h"

namespace ioct::sim {

/// Rows of the ILM band label below the ILM.
inline constexpr int kIlmBandPixels = 3;

/// Options of ExportDataset. Aggregate with defaults; Validate() throws std::invalid_argument.
struct DatasetOptions {
  std::string directory;  ///< created if missing; non-empty
  int count = 10;         ///< samples, 1 .. 1e6
  std::uint64_t seed = 1;
  std::vector<SceneKind> scenes{SceneKind::kAir, SceneKind::kTissue};  ///< cycled; non-empty
  /// Share of samples with lost B-scans, and the largest lost fraction drawn for them.
  double lost_share = 0.3;
  double max_lost_fraction = 0.08;
  int render_threads = 2;
  host::VolumeGeometry geometry{};  ///< scan of every sample (default: the paper's)
  void Validate() const;
};

/// Counts after an export.
struct DatasetSummary {
  int samples = 0;
  double seconds = 0.0;
  std::string error;  ///< empty when every file was written
};

/// Renders and writes options.count samples; `progress(done, count)` is called after each (may be
/// empty). Stops at the first file that cannot be written (summary.error names it). Throws only on
/// invalid options.
DatasetSummary ExportDataset(const DatasetOptions& options,
                             const std::function<void(int, int)>& progress = {});

}  // namespace ioct::sim
