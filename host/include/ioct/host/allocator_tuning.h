#pragma once
/// @file The C library's allocator set for a process that handles volumes and B-scans: buffers of
/// 0.1-32 MB (virtual B-scans, network tensors, layer-search planes, B-scan messages) change size from one
/// volume to the next, and glibc's defaults give each such buffer back to the kernel when it is freed
/// (mmap / heap trimming), so the next one of another size starts on fresh pages, one page fault per
/// 4 KiB. Measured in the closed loop on the 2-core VM (docs/vision.md, "The pose and the planning inside
/// the loop"): the planner's layer probe 94-150 ms with the defaults, 29-56 ms with this; the pose
/// 25-30 ms -> 18-26 ms. Freed memory stays with the process (its resident size stays at its peak).
///
/// Call once at the start of main(), before threads start, in host-side processes (ioct-host, ioct-demo,
/// the console, the evaluation tools). Not for the controller, which allocates nothing in its cycle.

#include <cstddef>
#include <string>

namespace ioct::host {

/// What TuneAllocatorForLargeBuffers set.
struct AllocatorTuning {
  bool applied = false;              ///< false: the C library refused (the message says which setting)
  std::size_t mmap_threshold_bytes = 0;  ///< buffers at least this large still come from mmap
  std::string message;
};

/// Keeps buffers up to 32 MiB (glibc's largest mmap threshold) in the heap and never trims the heap,
/// so a freed buffer is reused without page faults. glibc only (mallopt); elsewhere it does nothing and
/// says so. Never throws.
[[nodiscard]] AllocatorTuning TuneAllocatorForLargeBuffers();

}  // namespace ioct::host
