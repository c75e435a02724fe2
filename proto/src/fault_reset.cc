#include "ioct/proto/fault_reset.h"

#include "ioct/v1/motion.pb.h"

namespace ioct::proto {
namespace {

constexpr char kDomain[] = "ioct.v1.faultreset";  // 18 bytes: keeps these MACs apart from approval tokens

std::string Signature(std::uint64_t challenge, const ApprovalKey& key) {
  const Sha256Digest mac = HmacSha256(key.bytes(), AsBytes(CanonicalFaultResetEncoding(challenge)));
  return std::string(reinterpret_cast<const char*>(mac.data()), mac.size());
}

}  // namespace

std::string CanonicalFaultResetEncoding(std::uint64_t challenge) {
  std::string out(kDomain, sizeof(kDomain) - 1);
  for (int shift = 56; shift >= 0; shift -= 8) out.push_back(static_cast<char>((challenge >> shift) & 0xff));
  return out;
}

ioct::v1::FaultReset SignFaultReset(std::uint64_t challenge, const ApprovalKey& key,
                                    const std::string& reason) {
  ioct::v1::FaultReset reset;
  reset.set_challenge(challenge);
  reset.set_signature(Signature(challenge, key));
  reset.set_reason(reason);
  return reset;
}

LinkStatus VerifyFaultReset(const ioct::v1::FaultReset& reset, std::uint64_t expected_challenge,
                            const ApprovalKey& key) {
  if (reset.challenge() != expected_challenge) {
    return {LinkCode::kProtocol, "fault reset answers challenge " + std::to_string(reset.challenge()) +
                                     ", not the current one (" + std::to_string(expected_challenge) +
                                     "): stale or replayed"};
  }
  const std::string& signature = reset.signature();
  if (signature.empty()) return {LinkCode::kInvalid, "fault reset carries no signature"};
  if (signature.size() != kFaultResetSignatureBytes) {
    return {LinkCode::kInvalid, "fault reset signature has " + std::to_string(signature.size()) +
                                    " bytes; expected " + std::to_string(kFaultResetSignatureBytes)};
  }
  if (!ConstantTimeEqual(AsBytes(signature), AsBytes(Signature(expected_challenge, key)))) {
    return {LinkCode::kInvalid, "fault reset signature does not match the approval key"};
  }
  return LinkStatus::Ok();
}

void FaultResetChallenges::Next() {
  std::uint64_t next = DrawNonce();
  while (next == current_) next = DrawNonce();
  current_ = next;
}

}  // namespace ioct::proto
