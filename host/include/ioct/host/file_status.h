#pragma once
/// @file The status of reading or writing a file of outside bytes (npz_reader.h, heidelberg_vol_reader.h,
/// nrrd_io.h, volume_io.h): expected runtime failures are returned, never thrown (STYLE.md, Errors).

#include <string>
#include <utility>

namespace ioct::host {

/// Why a file could not be read (or, for WriteNrrd, written).
enum class FileCode {
  kOk,
  kIo,           ///< cannot open, read or write the file (errno text in the message)
  kFormat,       ///< the bytes are not a well-formed file of the expected format
  kUnsupported,  ///< well-formed, but a variant this reader does not handle (the message says which)
};

/// Stable text for a FileCode: "ok", "io", "format", "unsupported".
inline const char* FileCodeName(FileCode code) {
  switch (code) {
    case FileCode::kOk:
      return "ok";
    case FileCode::kIo:
      return "io";
    case FileCode::kFormat:
      return "format";
    case FileCode::kUnsupported:
      return "unsupported";
  }
  return "unknown";
}

/// Outcome of a file read or write: a code and, when not ok, a message naming the file and the problem.
class [[nodiscard]] FileStatus {
 public:
  FileStatus() = default;
  FileStatus(FileCode code, std::string message) : code_(code), message_(std::move(message)) {}
  static FileStatus Ok() { return {}; }
  bool ok() const { return code_ == FileCode::kOk; }
  FileCode code() const { return code_; }
  const std::string& message() const { return message_; }

 private:
  FileCode code_ = FileCode::kOk;
  std::string message_;
};

}  // namespace ioct::host
