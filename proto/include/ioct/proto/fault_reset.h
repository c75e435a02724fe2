#pragma once
/// @file The signature of a FaultReset (proto/ioct/v1/motion.proto): the operator's deliberate reset of the
/// controller's latched protective stops, authenticated with the approval key (the same HMAC-SHA256,
/// RFC 2104, as the approval token: approval_token.h) over the controller's challenge, so that a client
/// without the key cannot reset anything and a recorded reset cannot be replayed.
///
/// Canonical encoding (26 bytes): "ioct.v1.faultreset" (18 ASCII bytes), then the challenge (u64,
/// big-endian). signature = HMAC-SHA256(key, encoding), kFaultResetSignatureBytes raw bytes.
///
/// The challenge is issued by the controller (FaultResetChallenges) and sent in every ControllerState;
/// it changes with every reset whose signature was valid and at every start, so a signature opens one
/// reset only.

#include <cstdint>
#include <string>

#include "ioct/proto/approval_token.h"
#include "ioct/proto/status.h"

namespace ioct::v1 {
class FaultReset;
}

namespace ioct::proto {

/// Length of FaultReset.signature.
inline constexpr std::size_t kFaultResetSignatureBytes = 32;

/// The canonical encoding of a reset answering `challenge` (see the file comment).
std::string CanonicalFaultResetEncoding(std::uint64_t challenge);

/// A FaultReset answering `challenge`, signed with `key`; `reason` is for the controller's log.
ioct::v1::FaultReset SignFaultReset(std::uint64_t challenge, const ApprovalKey& key,
                                    const std::string& reason);

/// Ok when `reset` answers `expected_challenge` and its signature is the HMAC of that challenge under `key`
/// (constant-time comparison). kProtocol when it answers another challenge (a stale or replayed reset),
/// kInvalid when the signature is missing, has the wrong length or does not match; the message says which.
LinkStatus VerifyFaultReset(const ioct::v1::FaultReset& reset, std::uint64_t expected_challenge,
                            const ApprovalKey& key);

/// The controller's source of challenges: a random 64-bit value from std::random_device (the kernel's
/// generator on Linux) at construction and after each Next(), never 0 (0 is "no challenge" on the wire).
/// Not thread-safe.
class FaultResetChallenges {
 public:
  FaultResetChallenges() { Next(); }
  /// The challenge the next reset must answer.
  std::uint64_t current() const { return current_; }
  /// Retires the current challenge (a reset with a valid signature used it) and draws a new one.
  void Next();

 private:
  std::uint64_t current_ = 0;
};

}  // namespace ioct::proto
