#pragma once
// For the fuzz targets of readers that take a path (ReadNrrd, ReadNpz, ReadHeidelbergVol): one
// in-memory file (memfd) per process, rewritten with each input and named by its /proc/self/fd path,
// so each run opens it afresh at offset 0 without touching the disk.
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

namespace ioct::fuzz {

/// The path of this process's memory file after it was set to `data`; aborts when that fails (a
/// broken fuzzing setup, not a finding).
inline std::string MemoryFileWith(const std::uint8_t* data, std::size_t size) {
  static const int fd = memfd_create("ioct-fuzz-input", 0);
  if (fd < 0 || ftruncate(fd, 0) != 0) std::abort();
  for (std::size_t written = 0; written < size;) {
    const ssize_t n = pwrite(fd, data + written, size - written, static_cast<off_t>(written));
    if (n <= 0) std::abort();
    written += static_cast<std::size_t>(n);
  }
  return "/proc/self/fd/" + std::to_string(fd);
}

}  // namespace ioct::fuzz
