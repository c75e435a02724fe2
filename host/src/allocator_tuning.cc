#include "ioct/host/allocator_tuning.h"

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace ioct::host {

AllocatorTuning TuneAllocatorForLargeBuffers() {
  AllocatorTuning tuning;
#if defined(__GLIBC__)
  // glibc caps M_MMAP_THRESHOLD at 32 MiB on 64-bit (HEAP_MAX_SIZE / 2); setting it also stops the
  // threshold's own adjustment. A trim threshold above any heap keeps freed memory mapped.
  constexpr int kMmapThresholdBytes = 32 * 1024 * 1024;
  constexpr int kNeverTrimBytes = 0x7fffffff;
  if (mallopt(M_MMAP_THRESHOLD, kMmapThresholdBytes) != 1) {
    tuning.message = "mallopt(M_MMAP_THRESHOLD, 32 MiB) refused";
    return tuning;
  }
  if (mallopt(M_TRIM_THRESHOLD, kNeverTrimBytes) != 1) {
    tuning.message = "mallopt(M_TRIM_THRESHOLD, 2 GiB) refused";
    return tuning;
  }
  tuning.applied = true;
  tuning.mmap_threshold_bytes = kMmapThresholdBytes;
  tuning.message = "buffers below 32 MiB stay in the heap; the heap is not trimmed";
#else
  tuning.message = "not glibc: the allocator's defaults are kept";
#endif
  return tuning;
}

}  // namespace ioct::host
