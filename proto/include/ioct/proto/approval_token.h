#pragma once
/// @file The surgeon's approval token of a Plan: HMAC-SHA256 (RFC 2104, FIPS 198-1) keyed with a secret
/// shared by the host and the motion controller, over a canonical encoding of the plan id and every field
/// of every segment. The host computes it after the surgeon approves the plan; the controller recomputes
/// it and refuses a plan whose token does not match. A token therefore binds the approval to exactly the
/// motion that was shown to the surgeon: any change of a segment, of their order or of the plan id
/// invalidates it. It also binds the approval to one start of the controller (the nonce the controller
/// draws at start and publishes in ControllerState.approval_nonce) and to an expiry on the controller's
/// clock: a plan recorded before a restart, or approved and held back, is refused. Replay (the same plan
/// id or token twice), the nonce and the expiry are checked by the controller (plan_acceptance.h), not
/// here.
///
/// SHA-256 is implemented here (FIPS 180-4, formerly 180-2) so the controller needs no crypto library;
/// it is tested against the FIPS 180-2 and RFC 4231 vectors (tests/proto/approval_token_test.cc).
///
/// Canonical encoding (all integers big-endian, doubles as their IEEE-754 binary64 bit pattern
/// big-endian, -0.0 written as +0.0):
///   "ioct.v1.approval" (16 ASCII bytes), plan_id (u64), approval_nonce (u64),
///   approval_expires_controller_ns (i64, two's complement), segment count (u32), then per segment:
///   sequence_number (u32), phase (u32), start_R_um x,y,z (f64), end_R_um x,y,z (f64),
///   max_speed_um_per_s, max_accel_um_per_s2, contact_arc_length_um, contact_speed_um_per_s (f64),
///   hold_duration_ms (u32).
/// The approval_token and target_R_um fields are not part of it (the target is for logs only).

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "ioct/proto/status.h"

namespace ioct::v1 {
class ControllerState;
class Plan;
}

namespace ioct::proto {

/// A SHA-256 digest (32 bytes).
using Sha256Digest = std::array<std::uint8_t, 32>;

/// Incremental SHA-256 (FIPS 180-4). Feed any number of Update() calls, then Finish() once.
/// No heap allocation. Not thread-safe (one hasher per thread).
class Sha256 {
 public:
  Sha256();
  /// Appends `data` to the message.
  void Update(std::span<const std::uint8_t> data);
  /// Pads, finishes and returns the digest. The hasher must not be used afterwards.
  Sha256Digest Finish();

  /// One-shot digest of `data`.
  static Sha256Digest Of(std::span<const std::uint8_t> data);

 private:
  void Compress(const std::uint8_t* block);
  std::array<std::uint32_t, 8> state_;
  std::array<std::uint8_t, 64> block_{};
  std::size_t block_bytes_ = 0;
  std::uint64_t message_bytes_ = 0;
};

/// HMAC-SHA256 (RFC 2104) of `message` under `key` (any length; keys over 64 bytes are hashed first).
Sha256Digest HmacSha256(std::span<const std::uint8_t> key, std::span<const std::uint8_t> message);

/// True when `a` and `b` hold the same bytes. Takes the same time for any two inputs of one length (no
/// early exit on the first difference), so a comparison with a secret MAC leaks nothing about it.
bool ConstantTimeEqual(std::span<const std::uint8_t> a, std::span<const std::uint8_t> b);

/// `text`'s bytes (e.g. a protobuf `bytes` field) as a span.
std::span<const std::uint8_t> AsBytes(const std::string& text);

/// Shortest accepted approval key: the digest length, as RFC 2104 section 3 recommends.
inline constexpr std::size_t kMinApprovalKeyBytes = 32;
/// Length of an approval token (the raw HMAC-SHA256 output) in Plan.approval_token.
inline constexpr std::size_t kApprovalTokenBytes = 32;

/// The secret shared by host and controller. Configuration-time object: the factories throw
/// std::invalid_argument (bad text) or std::runtime_error (unreadable file) naming the problem and the
/// accepted form. Never logged.
class ApprovalKey {
 public:
  /// From hexadecimal text: at least 2 * kMinApprovalKeyBytes hex digits (an even number), surrounding
  /// whitespace ignored. Example: the output of `openssl rand -hex 32`.
  static ApprovalKey FromHex(const std::string& hex);
  /// Reads a key file holding the hexadecimal text described in FromHex. The file must be a regular file
  /// that neither group nor others may read or write (mode 0600 or stricter): a key others can read is
  /// no secret; refused with the mode found and the chmod that fixes it.
  static ApprovalKey FromFile(const std::string& path);
  /// A fresh random key of kMinApprovalKeyBytes (std::random_device), e.g. for one simulated session.
  static ApprovalKey Generate();
  /// From raw bytes; at least kMinApprovalKeyBytes.
  static ApprovalKey FromBytes(std::vector<std::uint8_t> bytes);

  std::span<const std::uint8_t> bytes() const { return bytes_; }
  /// Writes the key as a key file FromFile reads: hex text, created or truncated with mode 0600.
  /// Throws std::runtime_error naming the path and the system's reason.
  void WriteKeyFile(const std::string& path) const;

 private:
  explicit ApprovalKey(std::vector<std::uint8_t> bytes) : bytes_(std::move(bytes)) {}
  std::vector<std::uint8_t> bytes_;
};

/// The canonical encoding described in the file comment (deterministic, independent of protobuf's
/// serialisation).
std::string CanonicalPlanEncoding(const ioct::v1::Plan& plan);

/// The token for `plan` under `key`: kApprovalTokenBytes raw bytes for Plan.approval_token.
/// plan.approval_token itself is ignored, so a plan can be signed in place.
std::string ComputeApprovalToken(const ioct::v1::Plan& plan, const ApprovalKey& key);

/// What an approval is bound to besides the motion: the controller start it is meant for and its expiry.
struct ApprovalScope {
  std::uint64_t nonce = 0;                 ///< ControllerState.approval_nonce of the controller that runs it
  std::int64_t expires_controller_ns = 0;  ///< on the controller's clock (ControllerState.controller_time_ns)
};

/// The scope for the controller whose latest state is `state`: its nonce, expiring `validity` after that
/// state's time (the state is a few milliseconds old, so the approval lasts a little less than `validity`;
/// the controller refuses more than its ControllerConfig::max_approval_validity).
ApprovalScope ScopeFromState(const ioct::v1::ControllerState& state, std::chrono::nanoseconds validity);

/// A fresh random 64-bit value from std::random_device, never 0: the nonce of one controller start, a fault
/// reset challenge.
std::uint64_t DrawNonce();

/// The surgeon's approval of `plan`: sets its approval_nonce and approval_expires_controller_ns from `scope`,
/// then its approval_token (ComputeApprovalToken over all of it).
void SignPlan(ioct::v1::Plan* plan, const ApprovalScope& scope, const ApprovalKey& key);

/// Checks what the approval is bound to besides the motion (its token verified first, VerifyApprovalToken):
/// kProtocol when plan.approval_nonce is not `nonce` (approved for another controller start: a replay);
/// kInvalid when the approval expired before `now_ns` or lasts more than `max_validity` beyond it
/// (`max_validity_name` names that limit in the message). Times on the controller's clock, ns.
LinkStatus CheckApprovalScope(const ioct::v1::Plan& plan, std::uint64_t nonce, std::int64_t now_ns,
                              std::chrono::nanoseconds max_validity, const std::string& max_validity_name);

/// Ok when plan.approval_token equals ComputeApprovalToken(plan, key) (constant-time comparison).
/// kInvalid otherwise, saying whether the token is missing, has the wrong length or does not match.
LinkStatus VerifyApprovalToken(const ioct::v1::Plan& plan, const ApprovalKey& key);

}  // namespace ioct::proto
