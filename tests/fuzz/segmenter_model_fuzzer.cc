// libFuzzer target for the segmentation models' sidecar JSON (host/models/NAME.json beside NAME.onnx or
// NAME.pt, written by tools/train/export.py; segmenter_model.h), read by LoadSegmenterModelInfo when a
// segmenter is made (issue 14: the JSON inputs). The bytes are the sidecar. Contract: a description the
// preprocessing can use (input size positive multiples of 8, 2..16 classes, std_floor finite and > 0),
// or std::invalid_argument naming the file and the key. Any other exception, a crash or a sanitizer
// report (a number cast to int out of range included) is a finding.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>

#include "ioct/host/segmenter_model.h"
#include "memory_file.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  (void)ioct::fuzz::MemoryFileWith(data, size);
  static const std::string model = [] {
    const std::string sidecar = ioct::fuzz::MemoryFileLinkedAs("model.json");
    return sidecar.substr(0, sidecar.size() - 5) + ".onnx";  // its sidecar is the memory file
  }();
  ioct::host::SegmenterModelInfo info;
  try {
    info = ioct::host::LoadSegmenterModelInfo(model);
  } catch (const std::invalid_argument&) {
    return 0;  // refused, naming the file and the key (segmenter_test.cc checks the messages)
  }
  const bool size_ok = info.input_size.width >= 8 && info.input_size.width % 8 == 0 &&
                       info.input_size.height >= 8 && info.input_size.height % 8 == 0;
  if (!size_ok || info.class_names.size() < 2 || info.class_names.size() > 16 ||
      !std::isfinite(info.std_floor) || !(info.std_floor > 0.0F))
    std::abort();
  return 0;
}
