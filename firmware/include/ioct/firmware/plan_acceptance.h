#pragma once
/// @file Plan acceptance: the checks a Plan from the host passes before any of it reaches the cyclic
/// path, in this order (the first failure decides the Reject code):
///   1. an approval token is present                         -> REJECT_CODE_NOT_APPROVED
///   2. message-level validity, ioct::proto::ValidatePlan     -> REJECT_CODE_INVALID_MESSAGE
///      (finite numbers, known phases, increasing sequence numbers, contiguous segments)
///   3. the token is the HMAC of this plan under the key     -> REJECT_CODE_NOT_APPROVED
///   4. the approval is for this controller start: the plan's approval_nonce is the acceptor's (drawn at
///      every start, published in ControllerState.approval_nonce) -> REJECT_CODE_REPLAY
///   5. the approval has not expired and expires no later than max_approval_validity after now, on the
///      controller's clock                                    -> REJECT_CODE_NOT_APPROVED
///   6. neither the plan id nor the token was accepted before -> REJECT_CODE_REPLAY
///   7. robot limits: every point inside the workspace box and the joint limits, speeds and accelerations
///      within the configured maxima of the segment's phase, contact speed within its maximum
///                                                            -> REJECT_CODE_OUT_OF_LIMITS
/// A plan that passes is converted into PlanSegments and its id and token are consumed: they are never
/// accepted again, whatever then happens to the plan (the cyclic path may still refuse it as BUSY, FAULT
/// or not starting at the current position; the host then has to ask the surgeon again).
/// Every Reject message names the segment, the field, its value and the limit.
///
/// Frames and units: points in R, um (joint limits in Q: q = p_R - tip_offset_R_um); um/s; um/s^2.

#include <cstdint>
#include <set>
#include <string>
#include <unordered_set>

#include "ioct/firmware/controller_config.h"
#include "ioct/firmware/motion_types.h"
#include "ioct/proto/approval_token.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::firmware {

/// The outcome of PlanAcceptor::Accept.
struct [[nodiscard]] PlanVerdict {
  ioct::v1::RejectCode code = ioct::v1::REJECT_CODE_UNSPECIFIED;  ///< UNSPECIFIED when accepted
  std::string message;                                            ///< why not, for the Reject
  bool accepted() const { return code == ioct::v1::REJECT_CODE_UNSPECIFIED; }
};

/// Thread safety: not thread-safe; used by the communication thread only. Allocates (not for the
/// cyclic path).
class PlanAcceptor {
 public:
  /// `config` must be Validate()d; it is copied. `nonce` is this controller start's (never 0: a plan that
  /// carries none is never accepted).
  PlanAcceptor(const ControllerConfig& config, ioct::proto::ApprovalKey key, std::uint64_t nonce);

  /// Runs the checks above at `now` (the controller's clock, the one ControllerState.controller_time_ns
  /// reports). On acceptance fills `*out` (all segments, converted) and consumes the plan id and token.
  PlanVerdict Accept(const ioct::v1::Plan& plan, TimePoint now, PlanSegments* out);

  /// Checks one converted segment against the workspace, joint and phase limits (check 7).
  PlanVerdict CheckLimits(const Segment& segment) const;

  std::size_t accepted_plan_count() const { return used_plan_ids_.size(); }
  std::uint64_t nonce() const { return nonce_; }

 private:
  ControllerConfig config_;
  ioct::proto::ApprovalKey key_;
  std::uint64_t nonce_;
  std::unordered_set<std::uint64_t> used_plan_ids_;
  std::set<std::string> used_tokens_;
};

/// Converts a message-valid segment (ioct::proto::ValidateSegment passed) to the cyclic path's form.
Segment ToSegment(const ioct::v1::TrajectorySegment& segment);

/// ioct::v1::Phase for a Phase, and back. Precondition for FromProtoPhase: a valid, specified phase.
ioct::v1::Phase ToProtoPhase(Phase phase);
Phase FromProtoPhase(ioct::v1::Phase phase);

}  // namespace ioct::firmware
