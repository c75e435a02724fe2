#pragma once
/// @file CRC-64 as OpenIGTLink computes it over a message body (OpenIGTLink protocol, "Header": CRC-64
/// ECMA-182, polynomial 0x42F0E1EBA9EA3693, most significant bit first, initial value 0, no final xor;
/// the check value of "123456789" is 0x6C40DF5F0B497347). On x86-64 with PCLMULQDQ, folding by carry-less
/// multiplication (several GB/s: a full 100 MB volume in tens of milliseconds); elsewhere slice-by-8 tables
/// (about 1 GB/s; libOpenIGTLink's byte-wise table is about 0.2 GB/s).

#include <cstdint>
#include <span>

namespace ioct::host::service::igtl {

/// The CRC-64 of `bytes`, continuing from `crc` (0 for a new message). Thread-safe (constant tables).
std::uint64_t Crc64(std::span<const std::uint8_t> bytes, std::uint64_t crc = 0);

/// The same by the tables alone (the reference Crc64's fast path is tested against). Thread-safe.
std::uint64_t Crc64Portable(std::span<const std::uint8_t> bytes, std::uint64_t crc = 0);

}  // namespace ioct::host::service::igtl
