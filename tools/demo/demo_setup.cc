#include "demo_setup.h"

#include "ioct/host/intensity_bscan_classifier.h"

namespace ioct::demo {

std::unique_ptr<ioct::host::Segmenter> MakeBScanClasses(const std::string& bscan_model) {
  ioct::host::SegmenterOptions options;
  options.model_path = bscan_model;
  return ioct::host::MakeBScanClasses(options);
}

}  // namespace ioct::demo
