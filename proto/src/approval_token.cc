#include "ioct/proto/approval_token.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

#include "ioct/v1/motion.pb.h"

namespace ioct::proto {
namespace {

// FIPS 180-4 section 4.2.2: the first 32 bits of the fractional parts of the cube roots of the first
// 64 primes.
constexpr std::array<std::uint32_t, 64> kRoundConstants = {
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
    0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
    0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
    0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
    0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
    0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
    0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2};

// FIPS 180-4 section 5.3.3: initial hash value.
constexpr std::array<std::uint32_t, 8> kInitialState = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                                                        0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};

constexpr std::size_t kBlockBytes = 64;

void AppendU32(std::uint32_t value, std::string* out) {
  for (int shift = 24; shift >= 0; shift -= 8) out->push_back(static_cast<char>((value >> shift) & 0xff));
}

void AppendU64(std::uint64_t value, std::string* out) {
  for (int shift = 56; shift >= 0; shift -= 8) out->push_back(static_cast<char>((value >> shift) & 0xff));
}

void AppendF64(double value, std::string* out) {
  if (value == 0.0) value = 0.0;  // -0.0 and +0.0 compare equal; give them one encoding
  AppendU64(std::bit_cast<std::uint64_t>(value), out);
}

void AppendPoint(const ioct::v1::Point3Um& p, std::string* out) {
  AppendF64(p.x_um(), out);
  AppendF64(p.y_um(), out);
  AppendF64(p.z_um(), out);
}

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

std::span<const std::uint8_t> AsBytes(const std::string& text) {
  return {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()};
}

bool ConstantTimeEqual(std::span<const std::uint8_t> a, std::span<const std::uint8_t> b) {
  if (a.size() != b.size()) return false;
  std::uint8_t difference = 0;
  for (std::size_t i = 0; i < a.size(); ++i) difference |= static_cast<std::uint8_t>(a[i] ^ b[i]);
  return difference == 0;
}

Sha256::Sha256() : state_(kInitialState) {}

void Sha256::Compress(const std::uint8_t* block) {
  std::array<std::uint32_t, 64> w;
  for (int t = 0; t < 16; ++t) {
    w[t] = (std::uint32_t{block[4 * t]} << 24) | (std::uint32_t{block[4 * t + 1]} << 16) |
           (std::uint32_t{block[4 * t + 2]} << 8) | std::uint32_t{block[4 * t + 3]};
  }
  for (int t = 16; t < 64; ++t) {
    const std::uint32_t s0 = std::rotr(w[t - 15], 7) ^ std::rotr(w[t - 15], 18) ^ (w[t - 15] >> 3);
    const std::uint32_t s1 = std::rotr(w[t - 2], 17) ^ std::rotr(w[t - 2], 19) ^ (w[t - 2] >> 10);
    w[t] = w[t - 16] + s0 + w[t - 7] + s1;
  }
  std::uint32_t a = state_[0], b = state_[1], c = state_[2], d = state_[3];
  std::uint32_t e = state_[4], f = state_[5], g = state_[6], h = state_[7];
  for (int t = 0; t < 64; ++t) {
    const std::uint32_t sum1 = std::rotr(e, 6) ^ std::rotr(e, 11) ^ std::rotr(e, 25);
    const std::uint32_t choose = (e & f) ^ (~e & g);
    const std::uint32_t t1 = h + sum1 + choose + kRoundConstants[t] + w[t];
    const std::uint32_t sum0 = std::rotr(a, 2) ^ std::rotr(a, 13) ^ std::rotr(a, 22);
    const std::uint32_t majority = (a & b) ^ (a & c) ^ (b & c);
    const std::uint32_t t2 = sum0 + majority;
    h = g;
    g = f;
    f = e;
    e = d + t1;
    d = c;
    c = b;
    b = a;
    a = t1 + t2;
  }
  state_[0] += a;
  state_[1] += b;
  state_[2] += c;
  state_[3] += d;
  state_[4] += e;
  state_[5] += f;
  state_[6] += g;
  state_[7] += h;
}

void Sha256::Update(std::span<const std::uint8_t> data) {
  message_bytes_ += data.size();
  std::size_t offset = 0;
  if (block_bytes_ > 0) {
    const std::size_t take = std::min(kBlockBytes - block_bytes_, data.size());
    std::memcpy(block_.data() + block_bytes_, data.data(), take);
    block_bytes_ += take;
    offset = take;
    if (block_bytes_ < kBlockBytes) return;
    Compress(block_.data());
    block_bytes_ = 0;
  }
  for (; offset + kBlockBytes <= data.size(); offset += kBlockBytes) Compress(data.data() + offset);
  const std::size_t rest = data.size() - offset;
  if (rest > 0) std::memcpy(block_.data(), data.data() + offset, rest);
  block_bytes_ = rest;
}

Sha256Digest Sha256::Finish() {
  // FIPS 180-4 section 5.1.1: append 0x80, zeros up to 56 mod 64, then the length in bits (u64 BE).
  const std::uint64_t message_bits = message_bytes_ * 8;
  block_[block_bytes_++] = 0x80;
  if (block_bytes_ > kBlockBytes - 8) {
    std::memset(block_.data() + block_bytes_, 0, kBlockBytes - block_bytes_);
    Compress(block_.data());
    block_bytes_ = 0;
  }
  std::memset(block_.data() + block_bytes_, 0, kBlockBytes - 8 - block_bytes_);
  for (int i = 0; i < 8; ++i) block_[56 + i] = static_cast<std::uint8_t>(message_bits >> (56 - 8 * i));
  Compress(block_.data());
  Sha256Digest digest;
  for (int i = 0; i < 8; ++i) {
    for (int j = 0; j < 4; ++j) digest[4 * i + j] = static_cast<std::uint8_t>(state_[i] >> (24 - 8 * j));
  }
  return digest;
}

Sha256Digest Sha256::Of(std::span<const std::uint8_t> data) {
  Sha256 hasher;
  hasher.Update(data);
  return hasher.Finish();
}

Sha256Digest HmacSha256(std::span<const std::uint8_t> key, std::span<const std::uint8_t> message) {
  // RFC 2104 section 2: H(K XOR opad, H(K XOR ipad, text)), K padded with zeros to the block size.
  std::array<std::uint8_t, kBlockBytes> padded_key{};
  if (key.size() > kBlockBytes) {
    const Sha256Digest hashed = Sha256::Of(key);
    std::memcpy(padded_key.data(), hashed.data(), hashed.size());
  } else if (!key.empty()) {
    std::memcpy(padded_key.data(), key.data(), key.size());
  }
  std::array<std::uint8_t, kBlockBytes> pad;
  for (std::size_t i = 0; i < kBlockBytes; ++i) pad[i] = padded_key[i] ^ 0x36;
  Sha256 inner;
  inner.Update(pad);
  inner.Update(message);
  const Sha256Digest inner_digest = inner.Finish();
  for (std::size_t i = 0; i < kBlockBytes; ++i) pad[i] = padded_key[i] ^ 0x5c;
  Sha256 outer;
  outer.Update(pad);
  outer.Update(inner_digest);
  return outer.Finish();
}

ApprovalKey ApprovalKey::FromHex(const std::string& hex) {
  std::size_t begin = 0;
  std::size_t end = hex.size();
  while (begin < end && std::isspace(static_cast<unsigned char>(hex[begin]))) ++begin;
  while (end > begin && std::isspace(static_cast<unsigned char>(hex[end - 1]))) --end;
  const std::size_t digits = end - begin;
  if (digits % 2 != 0 || digits < 2 * kMinApprovalKeyBytes) {
    throw std::invalid_argument("ApprovalKey::FromHex: the key has " + std::to_string(digits) +
                                " hex digits; expected an even number >= " +
                                std::to_string(2 * kMinApprovalKeyBytes) + " (e.g. `openssl rand -hex 32`)");
  }
  std::vector<std::uint8_t> bytes(digits / 2);
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    const int high = HexValue(hex[begin + 2 * i]);
    const int low = HexValue(hex[begin + 2 * i + 1]);
    if (high < 0 || low < 0) {
      throw std::invalid_argument("ApprovalKey::FromHex: character at offset " +
                                  std::to_string(begin + 2 * i + (high < 0 ? 0 : 1)) +
                                  " is not a hexadecimal digit; expected only 0-9, a-f, A-F");
    }
    bytes[i] = static_cast<std::uint8_t>((high << 4) | low);
  }
  return ApprovalKey(std::move(bytes));
}

ApprovalKey ApprovalKey::FromFile(const std::string& path) {
  struct stat status {};
  if (::stat(path.c_str(), &status) != 0) {
    throw std::runtime_error("ApprovalKey::FromFile: cannot read the approval key file '" + path +
                             "': " + std::strerror(errno));
  }
  if (!S_ISREG(status.st_mode))
    throw std::runtime_error("ApprovalKey::FromFile: '" + path + "' is not a regular file");
  if ((status.st_mode & (S_IRWXG | S_IRWXO)) != 0) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(status.st_mode & 07777));
    throw std::runtime_error("ApprovalKey::FromFile: the approval key file '" + path + "' has mode " + mode +
                             ": group or others may read or write it, so it is no secret; expected 0600 "
                             "or stricter (chmod 600 '" + path + "')");
  }
  std::ifstream in(path);
  if (!in)
    throw std::runtime_error("ApprovalKey::FromFile: cannot read the approval key file '" + path + "'");
  std::ostringstream text;
  text << in.rdbuf();
  try {
    return FromHex(text.str());
  } catch (const std::invalid_argument& error) {
    throw std::invalid_argument("ApprovalKey::FromFile('" + path + "'): " + error.what());
  }
}

ApprovalKey ApprovalKey::Generate() {
  std::random_device device;
  std::vector<std::uint8_t> bytes(kMinApprovalKeyBytes);
  for (std::uint8_t& byte : bytes) byte = static_cast<std::uint8_t>(device() & 0xff);
  return ApprovalKey(std::move(bytes));
}

void ApprovalKey::WriteKeyFile(const std::string& path) const {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string text;
  for (const std::uint8_t byte : bytes_) {
    text.push_back(kDigits[byte >> 4]);
    text.push_back(kDigits[byte & 0xf]);
  }
  text.push_back('\n');
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd < 0) {
    throw std::runtime_error("ApprovalKey::WriteKeyFile: cannot create '" + path + "': " + std::strerror(errno));
  }
  // An existing file keeps its mode through O_CREAT: set it.
  bool ok = ::fchmod(fd, 0600) == 0;
  for (std::size_t written = 0; ok && written < text.size();) {
    const ssize_t n = ::write(fd, text.data() + written, text.size() - written);
    if (n < 0 && errno == EINTR) continue;
    ok = n > 0;
    if (ok) written += static_cast<std::size_t>(n);
  }
  const int error = errno;
  ok = (::close(fd) == 0) && ok;
  if (!ok) {
    throw std::runtime_error("ApprovalKey::WriteKeyFile: cannot write '" + path + "': " + std::strerror(error));
  }
}

ApprovalKey ApprovalKey::FromBytes(std::vector<std::uint8_t> bytes) {
  if (bytes.size() < kMinApprovalKeyBytes) {
    throw std::invalid_argument("ApprovalKey::FromBytes: the key has " + std::to_string(bytes.size()) +
                                " bytes; expected >= " + std::to_string(kMinApprovalKeyBytes));
  }
  return ApprovalKey(std::move(bytes));
}

std::string CanonicalPlanEncoding(const ioct::v1::Plan& plan) {
  std::string out = "ioct.v1.approval";
  out.reserve(16 + 28 + static_cast<std::size_t>(plan.segments_size()) * 120);
  AppendU64(plan.plan_id(), &out);
  AppendU64(plan.approval_nonce(), &out);
  AppendU64(static_cast<std::uint64_t>(plan.approval_expires_controller_ns()), &out);  // two's complement
  AppendU32(static_cast<std::uint32_t>(plan.segments_size()), &out);
  for (const ioct::v1::TrajectorySegment& segment : plan.segments()) {
    AppendU32(segment.sequence_number(), &out);
    AppendU32(static_cast<std::uint32_t>(segment.phase()), &out);
    AppendPoint(segment.start_r_um(), &out);
    AppendPoint(segment.end_r_um(), &out);
    AppendF64(segment.max_speed_um_per_s(), &out);
    AppendF64(segment.max_accel_um_per_s2(), &out);
    AppendF64(segment.contact_arc_length_um(), &out);
    AppendF64(segment.contact_speed_um_per_s(), &out);
    AppendU32(segment.hold_duration_ms(), &out);
  }
  return out;
}

std::string ComputeApprovalToken(const ioct::v1::Plan& plan, const ApprovalKey& key) {
  const Sha256Digest mac = HmacSha256(key.bytes(), AsBytes(CanonicalPlanEncoding(plan)));
  return std::string(reinterpret_cast<const char*>(mac.data()), mac.size());
}

std::uint64_t DrawNonce() {
  std::random_device device;
  std::uint64_t nonce = 0;
  while (nonce == 0) nonce = (static_cast<std::uint64_t>(device()) << 32) | device();
  return nonce;
}

ApprovalScope ScopeFromState(const ioct::v1::ControllerState& state, std::chrono::nanoseconds validity) {
  return {state.approval_nonce(), state.controller_time_ns() + validity.count()};
}

void SignPlan(ioct::v1::Plan* plan, const ApprovalScope& scope, const ApprovalKey& key) {
  plan->set_approval_nonce(scope.nonce);
  plan->set_approval_expires_controller_ns(scope.expires_controller_ns);
  plan->set_approval_token(ComputeApprovalToken(*plan, key));
}

LinkStatus CheckApprovalScope(const ioct::v1::Plan& plan, std::uint64_t nonce, std::int64_t now_ns,
                              std::chrono::nanoseconds max_validity, const std::string& max_validity_name) {
  const std::string id = "plan " + std::to_string(plan.plan_id()) + ": ";
  auto ms = [](double ns) {
    std::ostringstream text;
    text << 1e-6 * ns;
    return text.str();
  };
  if (plan.approval_nonce() != nonce) {
    return {LinkCode::kProtocol, id + "approved for another controller start (nonce " +
                                     std::to_string(plan.approval_nonce()) + ", this start's is " +
                                     std::to_string(nonce) +
                                     " in ControllerState.approval_nonce); the surgeon must approve it again"};
  }
  const std::int64_t expires_ns = plan.approval_expires_controller_ns();
  if (expires_ns < now_ns) {  // compared, not subtracted: any int64 on the wire
    return {LinkCode::kInvalid, id + "the approval expired " +
                                    ms(static_cast<double>(now_ns) - static_cast<double>(expires_ns)) +
                                    " ms ago (controller time " + std::to_string(now_ns) +
                                    " ns); the surgeon must approve it again"};
  }
  const double left_ns = static_cast<double>(expires_ns) - static_cast<double>(now_ns);
  if (left_ns > static_cast<double>(max_validity.count())) {
    return {LinkCode::kInvalid, id + "the approval is valid for another " + ms(left_ns) + " ms, more than " +
                                    max_validity_name + " = " + ms(static_cast<double>(max_validity.count()))};
  }
  return LinkStatus::Ok();
}

LinkStatus VerifyApprovalToken(const ioct::v1::Plan& plan, const ApprovalKey& key) {
  const std::string& token = plan.approval_token();
  if (token.empty()) {
    return {LinkCode::kInvalid, "plan " + std::to_string(plan.plan_id()) + " carries no approval token"};
  }
  if (token.size() != kApprovalTokenBytes) {
    return {LinkCode::kInvalid, "plan " + std::to_string(plan.plan_id()) + ": approval token has " +
                                    std::to_string(token.size()) + " bytes; expected " +
                                    std::to_string(kApprovalTokenBytes)};
  }
  if (!ConstantTimeEqual(AsBytes(token), AsBytes(ComputeApprovalToken(plan, key)))) {
    return {LinkCode::kInvalid, "plan " + std::to_string(plan.plan_id()) +
                                    ": approval token does not match this plan id, nonce, expiry and these "
                                    "segments"};
  }
  return LinkStatus::Ok();
}

}  // namespace ioct::proto
