#include "ioct/proto/fault_reset.h"

#include <doctest/doctest.h>

#include <cstdio>
#include <set>
#include <string>

#include "ioct/v1/motion.pb.h"

namespace {

using ioct::proto::ApprovalKey;
using ioct::proto::LinkCode;

const ApprovalKey& Key() {
  static const ApprovalKey key = ApprovalKey::FromHex(std::string(64, 'c'));  // 32 bytes of 0xcc
  return key;
}

std::string Hex(const std::string& bytes) {
  std::string out;
  char buffer[3];
  for (char byte : bytes) {
    std::snprintf(buffer, sizeof buffer, "%02x", static_cast<unsigned char>(byte));
    out += buffer;
  }
  return out;
}

}  // namespace

TEST_CASE("The fault reset encoding is the domain string followed by the challenge, big-endian") {
  const std::string encoding = ioct::proto::CanonicalFaultResetEncoding(0x0123456789abcdefULL);
  REQUIRE(encoding.size() == 26);
  CHECK(encoding.substr(0, 18) == "ioct.v1.faultreset");
  CHECK(Hex(encoding.substr(18)) == "0123456789abcdef");
}

TEST_CASE("SignFaultReset gives the HMAC-SHA256 of an independent implementation") {
  // Reference: Python's hmac.new(b"\xcc" * 32, b"ioct.v1.faultreset" + struct.pack(">Q", c), sha256).
  const ioct::v1::FaultReset reset =
      ioct::proto::SignFaultReset(0x0123456789abcdefULL, Key(), "after E-stop");
  CHECK(reset.challenge() == 0x0123456789abcdefULL);
  CHECK(reset.reason() == "after E-stop");
  CHECK(Hex(reset.signature()) == "1655b01406f1d5772badda308ac52f9d886865786b393f5480296ebfc0bc1f2b");
}

TEST_CASE("VerifyFaultReset accepts the current challenge signed with the key and says why it refuses") {
  const std::uint64_t challenge = 42;
  ioct::v1::FaultReset reset = ioct::proto::SignFaultReset(challenge, Key(), "");
  CHECK(ioct::proto::VerifyFaultReset(reset, challenge, Key()).ok());

  const ioct::proto::LinkStatus stale = ioct::proto::VerifyFaultReset(reset, challenge + 1, Key());
  CHECK(stale.code() == LinkCode::kProtocol);
  CHECK(stale.message().find("stale or replayed") != std::string::npos);

  const ApprovalKey other = ApprovalKey::FromHex(std::string(64, 'd'));
  const ioct::proto::LinkStatus forged = ioct::proto::VerifyFaultReset(reset, challenge, other);
  CHECK(forged.code() == LinkCode::kInvalid);
  CHECK(forged.message().find("does not match") != std::string::npos);

  std::string flipped = reset.signature();
  flipped[31] = static_cast<char>(flipped[31] ^ 1);
  reset.set_signature(flipped);
  CHECK(ioct::proto::VerifyFaultReset(reset, challenge, Key()).code() == LinkCode::kInvalid);
  reset.set_signature(flipped.substr(0, 31));
  CHECK(ioct::proto::VerifyFaultReset(reset, challenge, Key()).message().find("31 bytes") !=
        std::string::npos);
  reset.clear_signature();
  CHECK(ioct::proto::VerifyFaultReset(reset, challenge, Key()).message().find("no signature") !=
        std::string::npos);
}

TEST_CASE("FaultResetChallenges never repeats the retired challenge and never issues 0") {
  ioct::proto::FaultResetChallenges challenges;
  std::set<std::uint64_t> seen;
  for (int i = 0; i < 1000; ++i) {
    const std::uint64_t current = challenges.current();
    CHECK(current != 0);
    seen.insert(current);
    challenges.Next();
    CHECK(challenges.current() != current);
  }
  CHECK(seen.size() == 1000);  // 64 random bits: a collision in 1000 draws has probability ~3e-14
}
