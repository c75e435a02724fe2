#include "ioct/host/bscan_assembler.h"

#include <cmath>
#include <cstring>
#include <stdexcept>
#include <utility>

#include "checked_size.h"

namespace ioct::host {
namespace {

AssemblerStatus Reject(AssemblerCode code, std::string message) { return {code, std::move(message)}; }

}  // namespace

void BScanAssemblerOptions::Validate() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("BScanAssemblerOptions::Validate: " + what);
  };
  if (volume_timeout < std::chrono::milliseconds(1) || volume_timeout > std::chrono::seconds(60))
    fail("volume_timeout = " + std::to_string(volume_timeout.count()) + " ms; expected 1 ms .. 60 s");
  if (max_ascan_count < 1 || max_ascan_count > 65536)
    fail("max_ascan_count = " + std::to_string(max_ascan_count) + "; expected 1..65536");
  if (max_bscan_count < 1 || max_bscan_count > 65536)
    fail("max_bscan_count = " + std::to_string(max_bscan_count) + "; expected 1..65536");
  if (max_samples_per_ascan < 1 || max_samples_per_ascan > 65536)
    fail("max_samples_per_ascan = " + std::to_string(max_samples_per_ascan) + "; expected 1..65536");
  if (max_volume_bytes < 1 || max_volume_bytes > kMaxVolumeBytes)
    fail("max_volume_bytes = " + std::to_string(max_volume_bytes) + "; expected 1 .. 4 GiB (" +
         std::to_string(kMaxVolumeBytes) + ")");
}

const char* AssemblerCodeName(AssemblerCode code) {
  switch (code) {
    case AssemblerCode::kAccepted:
      return "accepted";
    case AssemblerCode::kInvalid:
      return "invalid";
    case AssemblerCode::kDuplicate:
      return "duplicate";
    case AssemblerCode::kStale:
      return "stale";
  }
  return "unknown";
}

BScanAssembler::BScanAssembler(const BScanAssemblerOptions& options) : options_(options) {
  options_.Validate();
}

void BScanAssembler::Start(const ioct::v1::BScan& bscan, const VolumeGeometry& geometry, SampleType type,
                           Clock::time_point now) {
  // Reuse the buffers when the geometry is unchanged: stale samples stay but are marked not present.
  if (!(fill_slot_.volume.geometry() == geometry) || fill_slot_.volume.sample_type() != type ||
      fill_slot_.volume.bytes().empty()) {
    fill_slot_.volume.Reset(geometry, type);
  }
  for (int j = 0; j < geometry.bscan_count; ++j) fill_slot_.volume.set_bscan_present(j, false);
  fill_slot_.projection.Reset(geometry);
  filling_ = true;
  any_volume_ = true;
  filling_info_ = AssembledVolumeInfo{};
  filling_info_.volume_id = bscan.volume_id();
  filling_info_.bscan_count = geometry.bscan_count;
  filling_info_.first_acquisition_time_ns = bscan.acquisition_time_ns();
  filling_info_.first_arrival = now;
}

void BScanAssembler::Restart() {
  // A fresh assembler's state, derived rather than listed, with this one's buffers moved in.
  Slot fill = std::move(fill_slot_);
  Slot ready = std::move(ready_slot_);
  *this = BScanAssembler(options_);
  fill_slot_ = std::move(fill);
  ready_slot_ = std::move(ready);
}

void BScanAssembler::HandOut(Clock::time_point now) {
  if (ready_) ++dropped_volumes_;
  std::swap(fill_slot_, ready_slot_);
  ready_info_ = filling_info_;
  ready_info_.complete = ready_info_.present_count == ready_info_.bscan_count;
  ready_info_.handed_out = now;
  ready_ = true;
  filling_ = false;
}

AssemblerStatus BScanAssembler::Add(const ioct::v1::BScan& bscan, Clock::time_point now) {
  if (bscan.sample_type() != ioct::v1::SAMPLE_TYPE_UINT8 &&
      bscan.sample_type() != ioct::v1::SAMPLE_TYPE_UINT16) {
    return Reject(AssemblerCode::kInvalid,
                  "sample_type " + std::to_string(bscan.sample_type()) + "; expected UINT8 or UINT16");
  }
  auto in_range = [](std::uint32_t v, int high) { return v >= 1 && v <= static_cast<std::uint32_t>(high); };
  if (!in_range(bscan.ascan_count(), options_.max_ascan_count) ||
      !in_range(bscan.bscan_count(), options_.max_bscan_count) ||
      !in_range(bscan.samples_per_ascan(), options_.max_samples_per_ascan)) {
    return Reject(AssemblerCode::kInvalid, "sizes " + std::to_string(bscan.ascan_count()) + " x " +
                                               std::to_string(bscan.bscan_count()) + " x " +
                                               std::to_string(bscan.samples_per_ascan()) + " outside 1.." +
                                               std::to_string(options_.max_ascan_count) + " x 1.." +
                                               std::to_string(options_.max_bscan_count) + " x 1.." +
                                               std::to_string(options_.max_samples_per_ascan));
  }
  if (bscan.bscan_index() >= bscan.bscan_count()) {
    return Reject(AssemblerCode::kInvalid, "bscan_index " + std::to_string(bscan.bscan_index()) +
                                               " >= bscan_count " + std::to_string(bscan.bscan_count()));
  }
  for (double spacing : {bscan.spacing_x_um(), bscan.spacing_y_um(), bscan.spacing_z_um()}) {
    if (!std::isfinite(spacing) || spacing <= 0.0) {
      return Reject(AssemblerCode::kInvalid,
                    "spacing " + std::to_string(spacing) + " um; expected finite and > 0");
    }
  }
  const SampleType type =
      bscan.sample_type() == ioct::v1::SAMPLE_TYPE_UINT8 ? SampleType::kUint8 : SampleType::kUint16;
  const std::size_t samples = static_cast<std::size_t>(bscan.ascan_count()) * bscan.samples_per_ascan();
  const std::size_t payload_bytes = samples * SampleBytes(type);
  // At most 2^16 x 2^16 x 2 bytes per B-scan, times 2^16 B-scans: 2^49, no overflow.
  const std::uint64_t volume_bytes = static_cast<std::uint64_t>(payload_bytes) * bscan.bscan_count();
  if (volume_bytes > options_.max_volume_bytes) {
    return Reject(AssemblerCode::kInvalid,
                  "volume of " + std::to_string(bscan.bscan_count()) + " B-scans x " +
                      std::to_string(payload_bytes) + " bytes = " + std::to_string(volume_bytes) +
                      " bytes; max_volume_bytes is " + std::to_string(options_.max_volume_bytes));
  }
  if (bscan.payload().size() != payload_bytes) {
    return Reject(AssemblerCode::kInvalid, "payload of " + std::to_string(bscan.payload().size()) +
                                               " bytes; expected " + std::to_string(payload_bytes));
  }
  VolumeGeometry geometry;
  geometry.ascan_count = static_cast<int>(bscan.ascan_count());
  geometry.bscan_count = static_cast<int>(bscan.bscan_count());
  geometry.samples_per_ascan = static_cast<int>(bscan.samples_per_ascan());
  geometry.spacing_x_um = bscan.spacing_x_um();
  geometry.spacing_y_um = bscan.spacing_y_um();
  geometry.spacing_z_um = bscan.spacing_z_um();

  if (filling_ && bscan.volume_id() < filling_info_.volume_id) {
    return Reject(AssemblerCode::kStale, "B-scan of volume " + std::to_string(bscan.volume_id()) +
                                             " while filling volume " +
                                             std::to_string(filling_info_.volume_id));
  }
  if (!filling_ && any_volume_ &&
      bscan.volume_id() <= (ready_ ? ready_info_.volume_id : filling_info_.volume_id)) {
    return Reject(AssemblerCode::kStale,
                  "B-scan of volume " + std::to_string(bscan.volume_id()) + ", which was already handed out");
  }
  if (filling_ && bscan.volume_id() > filling_info_.volume_id) HandOut(now);
  if (!filling_) Start(bscan, geometry, type, now);
  Volume& volume = fill_slot_.volume;
  if (!(volume.geometry() == geometry) || volume.sample_type() != type) {
    return Reject(AssemblerCode::kInvalid,
                  "the geometry or sample type changed within volume " + std::to_string(bscan.volume_id()));
  }
  const int j = static_cast<int>(bscan.bscan_index());
  if (volume.bscan_present(j)) {
    return Reject(AssemblerCode::kDuplicate, "B-scan " + std::to_string(j) + " of volume " +
                                                 std::to_string(bscan.volume_id()) + " arrived twice");
  }
  const std::size_t offset = static_cast<std::size_t>(j) * payload_bytes;
  std::memcpy(volume.bytes().data() + offset, bscan.payload().data(), payload_bytes);
  if (type == SampleType::kUint8) {
    fill_slot_.projection.AddBScan(j, std::span<const std::uint8_t>(volume.u8().subspan(offset, samples)));
  } else {
    fill_slot_.projection.AddBScan(j,
                                   std::span<const std::uint16_t>(volume.u16().subspan(offset / 2, samples)));
  }
  volume.set_bscan_present(j, true);
  ++filling_info_.present_count;
  if (filling_info_.present_count == filling_info_.bscan_count) HandOut(now);
  return {};
}

bool BScanAssembler::Poll(Clock::time_point now) {
  if (filling_ && now - filling_info_.first_arrival >= options_.volume_timeout) HandOut(now);
  return ready_;
}

bool BScanAssembler::TakeVolume(Volume* volume, AxialProjection* projection, AssembledVolumeInfo* info) {
  if (!ready_) return false;
  std::swap(*volume, ready_slot_.volume);
  std::swap(*projection, ready_slot_.projection);
  *info = ready_info_;
  ready_ = false;
  return true;
}

}  // namespace ioct::host
