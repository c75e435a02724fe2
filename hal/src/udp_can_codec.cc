#include "ioct/hal/udp_can_codec.h"

#include <bit>
#include <cstring>
#include <string_view>

#include "ioct/proto/check.h"

namespace ioct::hal {
namespace {

// ---- encoder: the msgpack forms msgpack-python 1.0 chooses for these values ----

class Writer {
 public:
  explicit Writer(std::span<char> out) : out_(out) {}
  bool ok() const { return ok_; }
  std::size_t size() const { return size_; }

  void Byte(std::uint8_t value) {
    if (size_ >= out_.size()) {
      ok_ = false;
      return;
    }
    out_[size_++] = static_cast<char>(value);
  }
  void BigEndian(std::uint64_t value, int bytes) {
    for (int i = bytes - 1; i >= 0; --i) Byte(static_cast<std::uint8_t>(value >> (8 * i)));
  }
  void Str(std::string_view text) {  // all our keys are < 32 bytes: fixstr
    Byte(static_cast<std::uint8_t>(0xA0 | text.size()));
    for (char c : text) Byte(static_cast<std::uint8_t>(c));
  }
  void Bool(bool value) { Byte(value ? 0xC3 : 0xC2); }
  void Nil() { Byte(0xC0); }
  void Unsigned(std::uint64_t value) {
    if (value < 0x80) {
      Byte(static_cast<std::uint8_t>(value));
    } else if (value <= 0xFF) {
      Byte(0xCC);
      BigEndian(value, 1);
    } else if (value <= 0xFFFF) {
      Byte(0xCD);
      BigEndian(value, 2);
    } else if (value <= 0xFFFFFFFFu) {
      Byte(0xCE);
      BigEndian(value, 4);
    } else {
      Byte(0xCF);
      BigEndian(value, 8);
    }
  }
  void Float64(double value) {
    Byte(0xCB);
    BigEndian(std::bit_cast<std::uint64_t>(value), 8);
  }
  void Bin(const std::uint8_t* data, std::size_t length) {
    Byte(0xC4);
    Byte(static_cast<std::uint8_t>(length));
    for (std::size_t i = 0; i < length; ++i) Byte(data[i]);
  }

 private:
  std::span<char> out_;
  std::size_t size_ = 0;
  bool ok_ = true;
};

// ---- decoder: a bounds-checked reader of the msgpack subset a python-can message map uses ----

enum class Kind { kNil, kBool, kInt, kFloat, kStr, kBin, kOther };

struct Value {
  Kind kind = Kind::kOther;
  bool boolean = false;
  std::int64_t integer = 0;  // kInt (uint64 above INT64_MAX is rejected)
  double real = 0.0;
  const std::uint8_t* bytes = nullptr;  // kStr / kBin
  std::size_t length = 0;
};

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> in) : in_(in) {}
  bool AtEnd() const { return position_ == in_.size(); }

  bool Byte(std::uint8_t& value) {
    if (position_ >= in_.size()) return false;
    value = in_[position_++];
    return true;
  }
  bool BigEndian(int bytes, std::uint64_t& value) {
    value = 0;
    for (int i = 0; i < bytes; ++i) {
      std::uint8_t b = 0;
      if (!Byte(b)) return false;
      value = value << 8 | b;
    }
    return true;
  }
  bool Span(std::size_t length, const std::uint8_t*& data) {
    if (in_.size() - position_ < length) return false;
    data = in_.data() + position_;
    position_ += length;
    return true;
  }
  bool MapHeader(std::size_t& entries) {
    std::uint8_t tag = 0;
    if (!Byte(tag)) return false;
    std::uint64_t n = 0;
    if ((tag & 0xF0) == 0x80) {
      entries = tag & 0x0F;
      return true;
    }
    if (tag == 0xDE && BigEndian(2, n)) {
      entries = n;
      return true;
    }
    if (tag == 0xDF && BigEndian(4, n)) {
      entries = n;
      return true;
    }
    return false;
  }
  // Reads one scalar value; containers (arrays, maps, ext) are reported as kOther and rejected.
  bool Read(Value& value) {
    std::uint8_t tag = 0;
    if (!Byte(tag)) return false;
    std::uint64_t n = 0;
    value = Value{};
    if (tag <= 0x7F) return Int(value, tag);
    if (tag >= 0xE0) return Int(value, static_cast<std::int8_t>(tag));
    if ((tag & 0xE0) == 0xA0) return Bytes(value, Kind::kStr, tag & 0x1F);
    switch (tag) {
      case 0xC0:
        value.kind = Kind::kNil;
        return true;
      case 0xC2:
        value.kind = Kind::kBool;
        value.boolean = false;
        return true;
      case 0xC3:
        value.kind = Kind::kBool;
        value.boolean = true;
        return true;
      case 0xC4:
        return BigEndian(1, n) && Bytes(value, Kind::kBin, n);
      case 0xC5:
        return BigEndian(2, n) && Bytes(value, Kind::kBin, n);
      case 0xC6:
        return BigEndian(4, n) && Bytes(value, Kind::kBin, n);
      case 0xCA:
        if (!BigEndian(4, n)) return false;
        value.kind = Kind::kFloat;
        value.real = std::bit_cast<float>(static_cast<std::uint32_t>(n));
        return true;
      case 0xCB:
        if (!BigEndian(8, n)) return false;
        value.kind = Kind::kFloat;
        value.real = std::bit_cast<double>(n);
        return true;
      case 0xCC:
        return BigEndian(1, n) && Int(value, static_cast<std::int64_t>(n));
      case 0xCD:
        return BigEndian(2, n) && Int(value, static_cast<std::int64_t>(n));
      case 0xCE:
        return BigEndian(4, n) && Int(value, static_cast<std::int64_t>(n));
      case 0xCF:
        return BigEndian(8, n) && n <= static_cast<std::uint64_t>(INT64_MAX) &&
               Int(value, static_cast<std::int64_t>(n));
      case 0xD0:
        return BigEndian(1, n) && Int(value, static_cast<std::int8_t>(n));
      case 0xD1:
        return BigEndian(2, n) && Int(value, static_cast<std::int16_t>(n));
      case 0xD2:
        return BigEndian(4, n) && Int(value, static_cast<std::int32_t>(n));
      case 0xD3:
        return BigEndian(8, n) && Int(value, static_cast<std::int64_t>(n));
      case 0xD9:
        return BigEndian(1, n) && Bytes(value, Kind::kStr, n);
      case 0xDA:
        return BigEndian(2, n) && Bytes(value, Kind::kStr, n);
      case 0xDB:
        return BigEndian(4, n) && Bytes(value, Kind::kStr, n);
      default:
        value.kind = Kind::kOther;
        return true;
    }
  }

 private:
  static bool Int(Value& value, std::int64_t integer) {
    value.kind = Kind::kInt;
    value.integer = integer;
    return true;
  }
  bool Bytes(Value& value, Kind kind, std::uint64_t length) {
    value.kind = kind;
    value.length = length;
    return Span(length, value.bytes);
  }

  std::span<const std::uint8_t> in_;
  std::size_t position_ = 0;
};

bool KeyIs(const Value& key, std::string_view name) {
  return key.kind == Kind::kStr && key.length == name.size() &&
         std::memcmp(key.bytes, name.data(), name.size()) == 0;
}

// python-can accepts anything truthy for its flags; msgpack from Python carries bool (or 0/1 ints).
bool AsBool(const Value& value, bool& out) {
  if (value.kind == Kind::kBool) {
    out = value.boolean;
    return true;
  }
  if (value.kind == Kind::kInt) {
    out = value.integer != 0;
    return true;
  }
  if (value.kind == Kind::kNil) {
    out = false;
    return true;
  }
  return false;
}

}  // namespace

std::size_t EncodeUdpCanFrame(const CanFrame& frame, double wall_time_s, std::span<char> out) {
  IOCT_CHECK(frame.Valid(), "EncodeUdpCanFrame: invalid frame id " + std::to_string(frame.id) + " dlc " +
                                std::to_string(frame.dlc));
  Writer w(out);
  w.Byte(0x8B);  // fixmap, 11 entries, python-can's key order
  w.Str("timestamp");
  w.Float64(wall_time_s);
  w.Str("arbitration_id");
  w.Unsigned(frame.id);
  w.Str("is_extended_id");
  w.Bool(frame.extended);
  w.Str("is_remote_frame");
  w.Bool(frame.remote);
  w.Str("is_error_frame");
  w.Bool(frame.error);
  w.Str("channel");
  w.Nil();
  w.Str("dlc");
  w.Unsigned(frame.dlc);
  w.Str("data");
  w.Bin(frame.data.data(), frame.remote ? 0 : frame.dlc);  // python-can: remote frames carry no data
  w.Str("is_fd");
  w.Bool(false);
  w.Str("bitrate_switch");
  w.Bool(false);
  w.Str("error_state_indicator");
  w.Bool(false);
  return w.ok() ? w.size() : 0;
}

HalStatus DecodeUdpCanFrame(std::span<const std::uint8_t> datagram, CanFrame& frame) {
  Reader reader(datagram);
  std::size_t entries = 0;
  if (!reader.MapHeader(entries)) {
    return HalStatus(HalCode::kMalformed, "udp_multicast datagram is not a msgpack map");
  }
  CanFrame decoded;
  decoded.timestamp = frame.timestamp;
  bool have_id = false;
  bool have_dlc = false;
  bool is_fd = false;
  std::int64_t dlc = 0;
  const std::uint8_t* data = nullptr;
  std::size_t data_length = 0;
  for (std::size_t i = 0; i < entries; ++i) {
    Value key;
    Value value;
    if (!reader.Read(key) || !reader.Read(value)) {
      return HalStatus(HalCode::kMalformed, "udp_multicast datagram truncated inside the message map");
    }
    if (key.kind != Kind::kStr) return HalStatus(HalCode::kMalformed, "message map key is not a string");
    if (value.kind == Kind::kOther) {
      return HalStatus::Format(HalCode::kMalformed, "message map value for '%.*s' is not a scalar",
                               static_cast<int>(key.length), reinterpret_cast<const char*>(key.bytes));
    }
    bool ok = true;
    if (KeyIs(key, "arbitration_id")) {
      ok = value.kind == Kind::kInt && value.integer >= 0 && value.integer <= CanFrame::kMaxExtendedId;
      decoded.id = static_cast<std::uint32_t>(value.integer);
      have_id = ok;
    } else if (KeyIs(key, "is_extended_id")) {
      ok = AsBool(value, decoded.extended);
    } else if (KeyIs(key, "is_remote_frame")) {
      ok = AsBool(value, decoded.remote);
    } else if (KeyIs(key, "is_error_frame")) {
      ok = AsBool(value, decoded.error);
    } else if (KeyIs(key, "is_fd")) {
      ok = AsBool(value, is_fd);
    } else if (KeyIs(key, "dlc")) {
      ok = value.kind == Kind::kInt;
      dlc = value.integer;
      have_dlc = ok;
    } else if (KeyIs(key, "data")) {
      ok = value.kind == Kind::kBin || value.kind == Kind::kStr || value.kind == Kind::kNil;
      data = value.bytes;
      data_length = value.length;
    } else if (KeyIs(key, "timestamp")) {
      ok = value.kind == Kind::kFloat || value.kind == Kind::kInt;
    }  // channel, bitrate_switch, error_state_indicator and unknown keys are ignored
    if (!ok) {
      return HalStatus::Format(HalCode::kMalformed,
                               "message map value for '%.*s' has the wrong type or range",
                               static_cast<int>(key.length), reinterpret_cast<const char*>(key.bytes));
    }
  }
  if (!reader.AtEnd()) return HalStatus(HalCode::kMalformed, "bytes after the message map");
  if (is_fd) return HalStatus(HalCode::kUnsupported, "CAN FD frame on a classic CAN bus");
  if (!have_id) return HalStatus(HalCode::kMalformed, "message map without 'arbitration_id'");
  if (data_length > 8) {
    return HalStatus::Format(HalCode::kMalformed, "%zu data bytes (classic CAN: at most 8)", data_length);
  }
  if (!have_dlc) dlc = static_cast<std::int64_t>(data_length);  // python-can derives dlc from data
  if (dlc < 0 || dlc > 8) {
    return HalStatus::Format(HalCode::kMalformed, "dlc %lld outside 0..8", static_cast<long long>(dlc));
  }
  if (!decoded.remote && static_cast<std::size_t>(dlc) != data_length) {
    return HalStatus::Format(HalCode::kMalformed, "dlc %lld but %zu data bytes", static_cast<long long>(dlc),
                             data_length);
  }
  if (!decoded.extended && !decoded.error && decoded.id > CanFrame::kMaxStandardId) {
    return HalStatus::Format(HalCode::kMalformed, "standard id 0x%X above 0x7FF", decoded.id);
  }
  decoded.dlc = static_cast<std::uint8_t>(dlc);
  if (data_length > 0) std::memcpy(decoded.data.data(), data, data_length);
  frame = decoded;
  return HalStatus::Ok();
}

}  // namespace ioct::hal
