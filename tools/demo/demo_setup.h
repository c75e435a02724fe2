#pragma once
/// @file Set-up shared by the demo and the console: the B-scan classes' source (the classical classifier
/// or a trained network). (Their approval key is drawn fresh per run, ApprovalKey::Generate: no key is
/// compiled in.)

#include <memory>
#include <string>

#include "ioct/host/segmenter.h"

namespace ioct::demo {

/// "classical" -> the intensity classifier; otherwise the model file for MakeSegmenter (throws
/// std::invalid_argument as MakeSegmenter does).
std::unique_ptr<ioct::host::Segmenter> MakeBScanClasses(const std::string& bscan_model);

}  // namespace ioct::demo
