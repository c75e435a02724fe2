#pragma once
/// @file ObjectDictionary: the simulated drive's CiA 301 object dictionary: typed entries addressed by
/// index:subindex with access rights, and a write hook per entry that may veto a value with an SDO
/// abort code (e.g. a mapping entry for an object that cannot be mapped).

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "ioct/drivers/canopen.h"

namespace ioct::tools {

enum class Access { kReadOnly, kReadWrite, kWriteOnly, kConstant };

/// One entry. Numeric entries hold 1, 2 or 4 bytes little-endian; strings any length.
struct ObjectEntry {
  std::vector<std::uint8_t> value;
  Access access = Access::kReadWrite;
  bool is_string = false;  ///< VISIBLE_STRING: any length accepted on write
  /// Called before a write is stored; returns an SDO abort code to refuse it (0 accepts).
  std::function<std::uint32_t(std::span<const std::uint8_t>)> on_write;
  /// Called after a write is stored.
  std::function<void()> after_write;
};

class ObjectDictionary {
 public:
  using Key = std::pair<std::uint16_t, std::uint8_t>;

  /// Adds or replaces an entry.
  ObjectEntry& AddU8(std::uint16_t index, std::uint8_t sub, std::uint8_t value, Access access);
  ObjectEntry& AddU16(std::uint16_t index, std::uint8_t sub, std::uint16_t value, Access access);
  ObjectEntry& AddU32(std::uint16_t index, std::uint8_t sub, std::uint32_t value, Access access);
  ObjectEntry& AddString(std::uint16_t index, std::uint8_t sub, const std::string& value, Access access);

  bool HasIndex(std::uint16_t index) const;
  ObjectEntry* Find(std::uint16_t index, std::uint8_t sub);
  const ObjectEntry* Find(std::uint16_t index, std::uint8_t sub) const;

  /// SDO read: the value or an abort code (0x06020000 no object, 0x06090011 no sub-index,
  /// 0x06010001 write-only).
  std::uint32_t Read(std::uint16_t index, std::uint8_t sub, std::vector<std::uint8_t>& value) const;
  /// SDO write: 0 or an abort code (0x06020000, 0x06090011, 0x06010002 read-only, 0x06070012/13 length
  /// too high/low, or the entry hook's code).
  std::uint32_t Write(std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> value);
  /// Internal write that ignores access rights and hooks (the device updating its own objects).
  void Set(std::uint16_t index, std::uint8_t sub, std::uint32_t value);
  std::uint32_t GetU32(std::uint16_t index, std::uint8_t sub) const;
  std::int32_t GetI32(std::uint16_t index, std::uint8_t sub) const {
    return static_cast<std::int32_t>(GetU32(index, sub));
  }

 private:
  std::map<Key, ObjectEntry> entries_;
};

}  // namespace ioct::tools
