#pragma once
/// @file Set-up shared by the demo and the console: the simulator's approval key and the B-scan
/// classes' source (the classical classifier or a trained network).

#include <memory>
#include <string>

#include "ioct/host/segmenter.h"
#include "ioct/proto/approval_token.h"

namespace ioct::demo {

/// The approval key of the simulated set-up (host and stand-in controller share it). Not for hardware:
/// a real controller reads its key from its configuration file.
ioct::proto::ApprovalKey SimulatorApprovalKey();
/// The same key as hexadecimal text, the format of the controller's approval_key_file.
std::string SimulatorApprovalKeyHex();

/// "classical" -> the intensity classifier; otherwise the model file for MakeSegmenter (throws
/// std::invalid_argument as MakeSegmenter does).
std::unique_ptr<ioct::host::Segmenter> MakeBScanClasses(const std::string& bscan_model);

}  // namespace ioct::demo
