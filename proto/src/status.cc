#include "ioct/proto/status.h"

namespace ioct::proto {

const char* LinkCodeName(LinkCode code) {
  switch (code) {
    case LinkCode::kOk: return "ok";
    case LinkCode::kClosed: return "closed";
    case LinkCode::kTimeout: return "timeout";
    case LinkCode::kOversize: return "oversize";
    case LinkCode::kBadPrefix: return "bad_prefix";
    case LinkCode::kTruncated: return "truncated";
    case LinkCode::kParse: return "parse";
    case LinkCode::kInvalid: return "invalid";
    case LinkCode::kProtocol: return "protocol";
    case LinkCode::kVersion: return "version";
    case LinkCode::kIo: return "io";
    case LinkCode::kAddress: return "address";
  }
  return "unknown";
}

std::string LinkStatus::ToString() const {
  if (ok()) return "ok";
  return std::string(LinkCodeName(code_)) + ": " + message_;
}

}  // namespace ioct::proto
