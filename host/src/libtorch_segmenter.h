#pragma once
/// @file The libtorch implementation of Segmenter (issue 4): runs the TorchScript export of the same
/// networks (host/models/NAME.pt) on the CPU or on CUDA, for GPU machines, since Debian's OpenCV has
/// no CUDA backend. Compiled only when CMake finds Torch (IOCT_HAVE_LIBTORCH).

#include <memory>
#include <string>

#include "ioct/host/segmenter.h"
#include "ioct/host/segmenter_model.h"

namespace ioct::host {

/// Builds the libtorch segmenter. Throws std::invalid_argument for an unreadable model or sidecar, or
/// kCuda when libtorch sees no CUDA device, or kOpenCl (libtorch has none). Note: the CPU thread count
/// is libtorch's process-wide at::set_num_threads(options.threads).
std::unique_ptr<Segmenter> MakeLibTorchSegmenter(const SegmenterOptions& options);

}  // namespace ioct::host
