#pragma once
/// @file Writes a rendered volume and its ground truth to a folder: volume.nrrd (host/nrrd_io.h),
/// truth.json (keys with units, docs/simulator.md), surfaces.nrrd (float32 maps, X x Y x 6, optical
/// depth in samples k, NaN = absent) and needle_mask.png (X columns x Y rows, 255 = A-scan crosses the
/// needle).

#include <nlohmann/json.hpp>
#include <string>

#include "ioct/host/nrrd_io.h"
#include "ioct/host/volume.h"
#include "ioct/sim/renderer.h"

namespace ioct::sim {

/// Names of the maps in surfaces.nrrd, in file order (axis 2).
inline constexpr const char* kSurfaceMapNames[6] = {
    "vitreous_surface_k", "ilm_k", "rpe_top_k", "bruch_k", "needle_top_k", "needle_bottom_k"};

/// truth.json content for `truth` (file names as referenced from it).
nlohmann::json GroundTruthToJson(const GroundTruth& truth);

/// Outcome of WriteRenderOutput: ok, or the file and the reason.
struct [[nodiscard]] WriteStatus {
  bool ok = true;
  std::string message;
};

/// Creates `directory` if needed and writes the four files. `encoding` applies to volume.nrrd.
WriteStatus WriteRenderOutput(const std::string& directory, const host::Volume& volume,
                              const GroundTruth& truth,
                              host::NrrdEncoding encoding = host::NrrdEncoding::kRaw);

/// Reads surfaces.nrrd back into truth's six maps (geometry from truth->scene.geometry must match).
WriteStatus ReadSurfaceMaps(const std::string& path, GroundTruth* truth);

}  // namespace ioct::sim
