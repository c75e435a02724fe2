#include "object_dictionary.h"

#include "ioct/drivers/sdo_abort.h"
#include "ioct/proto/check.h"

namespace ioct::tools {
namespace {

ObjectEntry MakeNumber(std::uint32_t value, std::size_t size, Access access) {
  ObjectEntry entry;
  entry.access = access;
  entry.value.resize(size);
  for (std::size_t i = 0; i < size; ++i) entry.value[i] = static_cast<std::uint8_t>(value >> (8 * i));
  return entry;
}

}  // namespace

ObjectEntry& ObjectDictionary::AddU8(std::uint16_t index, std::uint8_t sub, std::uint8_t value,
                                     Access access) {
  return entries_[{index, sub}] = MakeNumber(value, 1, access);
}
ObjectEntry& ObjectDictionary::AddU16(std::uint16_t index, std::uint8_t sub, std::uint16_t value,
                                      Access access) {
  return entries_[{index, sub}] = MakeNumber(value, 2, access);
}
ObjectEntry& ObjectDictionary::AddU32(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                                      Access access) {
  return entries_[{index, sub}] = MakeNumber(value, 4, access);
}
ObjectEntry& ObjectDictionary::AddString(std::uint16_t index, std::uint8_t sub, const std::string& value,
                                         Access access) {
  ObjectEntry entry;
  entry.access = access;
  entry.is_string = true;
  entry.value.assign(value.begin(), value.end());
  return entries_[{index, sub}] = std::move(entry);
}

bool ObjectDictionary::HasIndex(std::uint16_t index) const {
  const auto it = entries_.lower_bound({index, 0});
  return it != entries_.end() && it->first.first == index;
}

ObjectEntry* ObjectDictionary::Find(std::uint16_t index, std::uint8_t sub) {
  const auto it = entries_.find({index, sub});
  return it == entries_.end() ? nullptr : &it->second;
}

const ObjectEntry* ObjectDictionary::Find(std::uint16_t index, std::uint8_t sub) const {
  const auto it = entries_.find({index, sub});
  return it == entries_.end() ? nullptr : &it->second;
}

std::uint32_t ObjectDictionary::Read(std::uint16_t index, std::uint8_t sub,
                                     std::vector<std::uint8_t>& value) const {
  const ObjectEntry* entry = Find(index, sub);
  if (entry == nullptr)
    return HasIndex(index) ? drivers::sdo_abort::kNoSubindex : drivers::sdo_abort::kNoObject;
  if (entry->access == Access::kWriteOnly) return drivers::sdo_abort::kWriteOnly;
  value = entry->value;
  return 0;
}

std::uint32_t ObjectDictionary::Write(std::uint16_t index, std::uint8_t sub,
                                      std::span<const std::uint8_t> value) {
  ObjectEntry* entry = Find(index, sub);
  if (entry == nullptr)
    return HasIndex(index) ? drivers::sdo_abort::kNoSubindex : drivers::sdo_abort::kNoObject;
  if (entry->access == Access::kReadOnly || entry->access == Access::kConstant)
    return drivers::sdo_abort::kReadOnly;
  if (!entry->is_string) {
    if (value.size() > entry->value.size()) return drivers::sdo_abort::kLengthTooHigh;
    if (value.size() < entry->value.size()) return drivers::sdo_abort::kLengthTooLow;
  }
  if (entry->on_write) {
    if (const std::uint32_t abort = entry->on_write(value); abort != 0) return abort;
  }
  entry->value.assign(value.begin(), value.end());
  if (entry->after_write) entry->after_write();
  return 0;
}

void ObjectDictionary::Set(std::uint16_t index, std::uint8_t sub, std::uint32_t value) {
  ObjectEntry* entry = Find(index, sub);
  IOCT_CHECK(entry != nullptr && !entry->is_string,
             "ObjectDictionary::Set: no numeric object " + std::to_string(index) + ":" + std::to_string(sub));
  for (std::size_t i = 0; i < entry->value.size(); ++i)
    entry->value[i] = static_cast<std::uint8_t>(value >> (8 * i));
}

std::uint32_t ObjectDictionary::GetU32(std::uint16_t index, std::uint8_t sub) const {
  const ObjectEntry* entry = Find(index, sub);
  IOCT_CHECK(entry != nullptr && !entry->is_string, "ObjectDictionary::GetU32: no numeric object " +
                                                        std::to_string(index) + ":" + std::to_string(sub));
  std::uint32_t value = 0;
  for (std::size_t i = 0; i < entry->value.size(); ++i)
    value |= static_cast<std::uint32_t>(entry->value[i]) << (8 * i);
  return value;
}

}  // namespace ioct::tools
