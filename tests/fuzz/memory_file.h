#pragma once
// For the fuzz targets of readers that take a path (ReadNrrd, ReadNpz, ReadHeidelbergVol,
// LoadHostdConfig, LoadSegmenterModelInfo): one in-memory file (memfd) per process, rewritten with each
// input and named by its /proc/self/fd path, so each run opens it afresh at offset 0 without touching
// the disk.
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace ioct::fuzz {

/// This process's memory file; aborts when it cannot be made (a broken fuzzing setup, not a finding).
inline int MemoryFileDescriptor() {
  static const int fd = memfd_create("ioct-fuzz-input", 0);
  if (fd < 0) std::abort();
  return fd;
}

/// The path of this process's memory file after it was set to `data`; aborts when that fails (a
/// broken fuzzing setup, not a finding).
inline std::string MemoryFileWith(const std::uint8_t* data, std::size_t size) {
  const int fd = MemoryFileDescriptor();
  if (ftruncate(fd, 0) != 0) std::abort();
  for (std::size_t written = 0; written < size;) {
    const ssize_t n = pwrite(fd, data + written, size - written, static_cast<off_t>(written));
    if (n <= 0) std::abort();
    written += static_cast<std::size_t>(n);
  }
  return "/proc/self/fd/" + std::to_string(fd);
}

/// For readers that derive the path they open from the one they are given (LoadSegmenterModelInfo reads
/// MODEL.json beside MODEL.onnx): `directory/name`, a symbolic link to the memory file in a directory
/// of this process's own (made on the first call, removed at exit). Set the content with MemoryFileWith.
inline std::string MemoryFileLinkedAs(const std::string& name) {
  static const std::filesystem::path directory = [] {
    std::string pattern = (std::filesystem::temp_directory_path() / "ioct-fuzz-XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) std::abort();
    static const std::filesystem::path made = pattern;
    std::atexit([] {
      std::error_code ignored;
      std::filesystem::remove_all(made, ignored);
    });
    return made;
  }();
  const std::filesystem::path link = directory / name;
  std::error_code error;
  if (!std::filesystem::is_symlink(link, error)) {
    std::filesystem::create_symlink("/proc/self/fd/" + std::to_string(MemoryFileDescriptor()), link, error);
    if (error) std::abort();
  }
  return link.string();
}

}  // namespace ioct::fuzz
