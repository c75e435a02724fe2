#include "ioct/proto/approval_token.h"

#include <doctest/doctest.h>
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "ioct/v1/motion.pb.h"

namespace {

using ioct::proto::ApprovalKey;
using ioct::proto::HmacSha256;
using ioct::proto::LinkCode;
using ioct::proto::Sha256;
using ioct::proto::Sha256Digest;

std::string Hex(const Sha256Digest& digest) {
  std::string out;
  char buffer[3];
  for (std::uint8_t byte : digest) {
    std::snprintf(buffer, sizeof buffer, "%02x", byte);
    out += buffer;
  }
  return out;
}

std::span<const std::uint8_t> Bytes(const std::string& text) {
  return {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()};
}

const std::string kKeyHex = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff";

ioct::v1::Plan TwoSegmentPlan() {
  ioct::v1::Plan plan;
  plan.set_plan_id(42);
  for (int i = 0; i < 2; ++i) {
    ioct::v1::TrajectorySegment* segment = plan.add_segments();
    segment->set_sequence_number(static_cast<std::uint32_t>(i + 1));
    segment->set_phase(i == 0 ? ioct::v1::PHASE_FREE_SPACE : ioct::v1::PHASE_APPROACH);
    segment->mutable_start_r_um()->set_x_um(100.0 * i);
    segment->mutable_end_r_um()->set_x_um(100.0 * (i + 1));
    segment->set_max_speed_um_per_s(500.0);
    segment->set_max_accel_um_per_s2(2000.0);
    segment->set_contact_arc_length_um(i == 0 ? -1.0 : 50.0);
    segment->set_contact_speed_um_per_s(i == 0 ? 0.0 : 100.0);
  }
  return plan;
}

}  // namespace

TEST_CASE("Sha256 matches the FIPS 180-2 appendix vectors") {
  CHECK(Hex(Sha256::Of(Bytes("abc"))) == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  CHECK(Hex(Sha256::Of(Bytes(""))) == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  CHECK(Hex(Sha256::Of(Bytes("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"))) ==
        "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

TEST_CASE("Sha256 of a million 'a' fed in uneven pieces matches FIPS 180-2") {
  Sha256 hasher;
  const std::string chunk(997, 'a');  // a prime-sized chunk crosses block boundaries everywhere
  std::size_t fed = 0;
  while (fed < 1000000) {
    const std::size_t take = std::min<std::size_t>(chunk.size(), 1000000 - fed);
    hasher.Update(Bytes(chunk).first(take));
    fed += take;
  }
  CHECK(Hex(hasher.Finish()) == "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST_CASE("Sha256 padding is right for every message length around the block boundary") {
  // Lengths 55, 56 and 64 take the one-block and two-block padding paths; compare one-shot against
  // byte-at-a-time feeding and against the known digest of 56 and 64 'a's.
  for (std::size_t length = 50; length <= 70; ++length) {
    const std::string message(length, 'a');
    Sha256 bytewise;
    for (char c : message) bytewise.Update(Bytes(std::string(1, c)));
    CHECK(Hex(bytewise.Finish()) == Hex(Sha256::Of(Bytes(message))));
  }
  CHECK(Hex(Sha256::Of(Bytes(std::string(64, 'a')))) ==
        "ffe054fe7ae0cb6dc65c3af9b61d5209f439851db43d0ba5997337df154668eb");
}

TEST_CASE("HmacSha256 matches the RFC 4231 test cases") {
  CHECK(Hex(HmacSha256(std::vector<std::uint8_t>(20, 0x0b), Bytes("Hi There"))) ==
        "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7");
  CHECK(Hex(HmacSha256(Bytes("Jefe"), Bytes("what do ya want for nothing?"))) ==
        "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843");
  CHECK(Hex(HmacSha256(std::vector<std::uint8_t>(20, 0xaa), std::vector<std::uint8_t>(50, 0xdd))) ==
        "773ea91e36800e46854db8ebd09181a72959098b3ef8c122d9635514ced565fe");
  std::vector<std::uint8_t> key4;
  for (std::uint8_t b = 1; b <= 25; ++b) key4.push_back(b);
  CHECK(Hex(HmacSha256(key4, std::vector<std::uint8_t>(50, 0xcd))) ==
        "82558a389a443c0ea4cc819899f2083a85f0faa3e578f8077a2e3ff46729665b");
  const std::vector<std::uint8_t> long_key(131, 0xaa);
  CHECK(Hex(HmacSha256(long_key, Bytes("Test Using Larger Than Block-Size Key - Hash Key First"))) ==
        "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54");
  CHECK(Hex(HmacSha256(long_key, Bytes("This is a test using a larger than block-size key and a larger than "
                                       "block-size data. The key needs to be hashed before being used by "
                                       "the HMAC algorithm."))) ==
        "9b09ffa71b942fcb27635fbcd5b0e944bfdc63644f0713938a7f51535c3a35e2");
}

TEST_CASE("ApprovalKey refuses short, odd-length and non-hex keys and names the accepted form") {
  CHECK_THROWS_WITH_AS(ApprovalKey::FromHex("0011"), doctest::Contains(">= 64"), std::invalid_argument);
  CHECK_THROWS_AS(ApprovalKey::FromHex(kKeyHex + "0"), std::invalid_argument);
  std::string bad = kKeyHex;
  bad[10] = 'g';
  CHECK_THROWS_WITH_AS(ApprovalKey::FromHex(bad), doctest::Contains("offset 10"), std::invalid_argument);
  CHECK_THROWS_AS(ApprovalKey::FromBytes(std::vector<std::uint8_t>(31, 1)), std::invalid_argument);
  CHECK(ApprovalKey::FromHex("  " + kKeyHex + "\n").bytes().size() == 32);
  CHECK_THROWS_AS(ApprovalKey::FromFile("/nonexistent/ioct/key"), std::runtime_error);
}

TEST_CASE("ApprovalKey reads a hex key file") {
  const std::string path = std::string(IOCT_BINARY_DIR) + "/approval_token_test.key";
  std::ofstream(path) << kKeyHex << "\n";
  REQUIRE(::chmod(path.c_str(), 0600) == 0);
  const ApprovalKey key = ApprovalKey::FromFile(path);
  CHECK(key.bytes()[0] == 0x00);
  CHECK(key.bytes()[31] == 0xff);
  REQUIRE(::chmod(path.c_str(), 0400) == 0);  // read-only for its owner: fine
  CHECK(ApprovalKey::FromFile(path).bytes()[31] == 0xff);
  std::remove(path.c_str());
}

TEST_CASE("ApprovalKey refuses a key file that group or others may read or write, naming the mode and the fix") {
  const std::string path = std::string(IOCT_BINARY_DIR) + "/approval_token_test_open.key";
  std::ofstream(path) << kKeyHex << "\n";
  for (const mode_t mode : {0644, 0640, 0604, 0620, 0602}) {
    REQUIRE(::chmod(path.c_str(), mode) == 0);
    CHECK_THROWS_WITH_AS(ApprovalKey::FromFile(path), doctest::Contains("chmod 600"), std::runtime_error);
  }
  REQUIRE(::chmod(path.c_str(), 0644) == 0);
  CHECK_THROWS_WITH_AS(ApprovalKey::FromFile(path), doctest::Contains("mode 0644"), std::runtime_error);
  std::remove(path.c_str());
  CHECK_THROWS_WITH_AS(ApprovalKey::FromFile(std::string(IOCT_BINARY_DIR)), doctest::Contains("not a regular file"),
                       std::runtime_error);
}

TEST_CASE("A generated key is random, and its key file has mode 0600 and reads back as the same key") {
  const std::string path = std::string(IOCT_BINARY_DIR) + "/approval_token_test_generated.key";
  std::ofstream(path) << "old content, world readable\n";
  REQUIRE(::chmod(path.c_str(), 0666) == 0);
  const ApprovalKey key = ApprovalKey::Generate();
  CHECK(key.bytes().size() == ioct::proto::kMinApprovalKeyBytes);
  const ApprovalKey other = ApprovalKey::Generate();
  CHECK_FALSE(std::equal(key.bytes().begin(), key.bytes().end(), other.bytes().begin()));
  key.WriteKeyFile(path);
  struct stat status {};
  REQUIRE(::stat(path.c_str(), &status) == 0);
  CHECK((status.st_mode & 0777) == 0600);
  const ApprovalKey read = ApprovalKey::FromFile(path);
  CHECK(std::equal(key.bytes().begin(), key.bytes().end(), read.bytes().begin(), read.bytes().end()));
  std::remove(path.c_str());
  CHECK_THROWS_WITH_AS(key.WriteKeyFile("/nonexistent/ioct/key"), doctest::Contains("/nonexistent/ioct/key"),
                       std::runtime_error);
}

TEST_CASE("An approval token verifies for its plan and fails for any change of a segment or plan id") {
  const ApprovalKey key = ApprovalKey::FromHex(kKeyHex);
  ioct::v1::Plan plan = TwoSegmentPlan();
  plan.set_approval_token(ioct::proto::ComputeApprovalToken(plan, key));
  CHECK(plan.approval_token().size() == ioct::proto::kApprovalTokenBytes);
  CHECK(ioct::proto::VerifyApprovalToken(plan, key).ok());

  ioct::v1::Plan other_id = plan;
  other_id.set_plan_id(43);
  CHECK(ioct::proto::VerifyApprovalToken(other_id, key).code() == LinkCode::kInvalid);

  ioct::v1::Plan moved = plan;
  moved.mutable_segments(1)->mutable_end_r_um()->set_z_um(1e-9);
  CHECK_FALSE(ioct::proto::VerifyApprovalToken(moved, key).ok());

  ioct::v1::Plan faster = plan;
  faster.mutable_segments(0)->set_max_speed_um_per_s(501.0);
  CHECK_FALSE(ioct::proto::VerifyApprovalToken(faster, key).ok());

  ioct::v1::Plan contact = plan;
  contact.mutable_segments(1)->set_contact_speed_um_per_s(100.5);
  CHECK_FALSE(ioct::proto::VerifyApprovalToken(contact, key).ok());

  ioct::v1::Plan dropped = plan;
  dropped.mutable_segments()->RemoveLast();
  CHECK_FALSE(ioct::proto::VerifyApprovalToken(dropped, key).ok());

  const ApprovalKey other_key = ApprovalKey::FromHex(std::string(64, '7'));
  CHECK_FALSE(ioct::proto::VerifyApprovalToken(plan, other_key).ok());

  // The nonce (the controller start) and the expiry are signed.
  ioct::v1::Plan other_start = plan;
  other_start.set_approval_nonce(plan.approval_nonce() + 1);
  CHECK_FALSE(ioct::proto::VerifyApprovalToken(other_start, key).ok());
  ioct::v1::Plan later = plan;
  later.set_approval_expires_controller_ns(plan.approval_expires_controller_ns() + 1);
  CHECK_FALSE(ioct::proto::VerifyApprovalToken(later, key).ok());

  // The target is for logs and checks only and is not signed.
  ioct::v1::Plan target = plan;
  target.mutable_target_r_um()->set_x_um(5.0);
  CHECK(ioct::proto::VerifyApprovalToken(target, key).ok());
}

TEST_CASE("VerifyApprovalToken says whether the token is missing or has the wrong length") {
  const ApprovalKey key = ApprovalKey::FromHex(kKeyHex);
  ioct::v1::Plan plan = TwoSegmentPlan();
  const ioct::proto::LinkStatus missing = ioct::proto::VerifyApprovalToken(plan, key);
  CHECK(missing.code() == LinkCode::kInvalid);
  CHECK(missing.message().find("no approval token") != std::string::npos);
  plan.set_approval_token("short");
  CHECK(ioct::proto::VerifyApprovalToken(plan, key).message().find("5 bytes") != std::string::npos);
}

TEST_CASE("The canonical encoding carries the nonce and the expiry big-endian after the plan id") {
  ioct::v1::Plan plan = TwoSegmentPlan();
  plan.set_plan_id(0x0102030405060708);
  plan.set_approval_nonce(0x1112131415161718);
  plan.set_approval_expires_controller_ns(-2);  // two's complement
  const std::string encoding = ioct::proto::CanonicalPlanEncoding(plan);
  CHECK(encoding.substr(0, 16) == "ioct.v1.approval");
  CHECK(encoding.substr(16, 8) == std::string("\x01\x02\x03\x04\x05\x06\x07\x08", 8));
  CHECK(encoding.substr(24, 8) == std::string("\x11\x12\x13\x14\x15\x16\x17\x18", 8));
  CHECK(encoding.substr(32, 8) == std::string("\xff\xff\xff\xff\xff\xff\xff\xfe", 8));
  CHECK(encoding.substr(40, 4) == std::string("\x00\x00\x00\x02", 4));
}

TEST_CASE("SignPlan binds the plan to the scope, and ScopeFromState reads it from the controller's state") {
  const ApprovalKey key = ApprovalKey::FromHex(kKeyHex);
  ioct::v1::ControllerState state;
  state.set_approval_nonce(99);
  state.set_controller_time_ns(5'000'000'000);
  const ioct::proto::ApprovalScope scope = ioct::proto::ScopeFromState(state, std::chrono::seconds(10));
  CHECK(scope.nonce == 99);
  CHECK(scope.expires_controller_ns == 15'000'000'000);
  ioct::v1::Plan plan = TwoSegmentPlan();
  ioct::proto::SignPlan(&plan, scope, key);
  CHECK(plan.approval_nonce() == 99);
  CHECK(plan.approval_expires_controller_ns() == 15'000'000'000);
  CHECK(ioct::proto::VerifyApprovalToken(plan, key).ok());
  CHECK(ioct::proto::DrawNonce() != 0);
  CHECK(ioct::proto::DrawNonce() != ioct::proto::DrawNonce());
}

TEST_CASE("The canonical encoding treats -0.0 like +0.0 and has a fixed size per segment") {
  ioct::v1::Plan plan = TwoSegmentPlan();
  const std::string encoding = ioct::proto::CanonicalPlanEncoding(plan);
  CHECK(encoding.size() == 16 + 8 + 8 + 8 + 4 + 2 * (4 + 4 + 6 * 8 + 4 * 8 + 4));
  plan.mutable_segments(0)->mutable_start_r_um()->set_y_um(-0.0);
  CHECK(ioct::proto::CanonicalPlanEncoding(plan) == encoding);
}

TEST_CASE("CheckApprovalScope tells a replay from an expired or overlong approval and names the limit") {
  ioct::v1::Plan plan = TwoSegmentPlan();
  plan.set_approval_nonce(7);
  plan.set_approval_expires_controller_ns(10'000'000'000);
  const auto limit = std::chrono::seconds(60);
  CHECK(ioct::proto::CheckApprovalScope(plan, 7, 5'000'000'000, limit, "the limit").ok());
  CHECK(ioct::proto::CheckApprovalScope(plan, 8, 5'000'000'000, limit, "the limit").code() == LinkCode::kProtocol);
  const ioct::proto::LinkStatus expired = ioct::proto::CheckApprovalScope(plan, 7, 12'000'000'000, limit, "x");
  CHECK(expired.code() == LinkCode::kInvalid);
  CHECK(expired.message().find("expired 2000 ms ago") != std::string::npos);
  const ioct::proto::LinkStatus overlong =
      ioct::proto::CheckApprovalScope(plan, 7, 0, std::chrono::seconds(5), "max_approval_validity_ms");
  CHECK(overlong.code() == LinkCode::kInvalid);
  CHECK(overlong.message().find("more than max_approval_validity_ms = 5000") != std::string::npos);
}
