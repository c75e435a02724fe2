#include "demo_setup.h"

#include "ioct/host/intensity_bscan_classifier.h"

namespace ioct::demo {

std::string SimulatorApprovalKeyHex() {
  return "6f63742d64656d6f2d6b65792d6e6f742d666f722d7573652d6f6e2d6877212121";
}

ioct::proto::ApprovalKey SimulatorApprovalKey() {
  return ioct::proto::ApprovalKey::FromHex(SimulatorApprovalKeyHex());
}

std::unique_ptr<ioct::host::Segmenter> MakeBScanClasses(const std::string& bscan_model) {
  if (bscan_model == "classical") return ioct::host::MakeIntensityBScanClassifier();
  ioct::host::SegmenterOptions options;
  options.model_path = bscan_model;
  return ioct::host::MakeSegmenter(options);
}

}  // namespace ioct::demo
