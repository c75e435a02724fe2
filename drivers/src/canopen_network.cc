#include "ioct/drivers/canopen_network.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace ioct::drivers {

void CanopenNetworkOptions::Validate() const {
  if (max_frames_per_poll < 1 || max_frames_per_poll > 1024) {
    throw std::invalid_argument("CanopenNetworkOptions: max_frames_per_poll " +
                                std::to_string(max_frames_per_poll) + " outside 1..1024");
  }
  if (heartbeat_node_id > kMaxNodeId) {
    throw std::invalid_argument("CanopenNetworkOptions: heartbeat_node_id " +
                                std::to_string(heartbeat_node_id) + " outside 1..127 (0 = no heartbeat)");
  }
  if (heartbeat_node_id != 0 && (heartbeat_period.count() < 1 || heartbeat_period.count() > 65535)) {
    throw std::invalid_argument("CanopenNetworkOptions: heartbeat_period " +
                                std::to_string(heartbeat_period.count()) + " ms outside 1..65535");
  }
}

CanopenNetwork::CanopenNetwork(hal::CanBus& bus, CanopenNetworkOptions options)
    : bus_(bus),
      options_((options.Validate(), options)),
      nmt_(bus),
      sync_(bus, options.sync_counter_overflow) {
  drive_by_node_.fill(-1);
  if (options_.heartbeat_node_id != 0)
    heartbeat_.emplace(bus, options_.heartbeat_node_id, options_.heartbeat_period);
}

void CanopenNetwork::AddDrive(Cia402Drive& drive) {
  if (drive_count_ == kMaxDrives) {
    throw std::invalid_argument("CanopenNetwork::AddDrive: more than " + std::to_string(kMaxDrives) +
                                " drives");
  }
  if (drive_by_node_[drive.node_id()] >= 0) {
    throw std::invalid_argument("CanopenNetwork::AddDrive: node id " + std::to_string(drive.node_id()) +
                                " registered twice");
  }
  if (drive.node_id() == options_.heartbeat_node_id) {
    throw std::invalid_argument("CanopenNetwork::AddDrive: node id " + std::to_string(drive.node_id()) +
                                " is the master's own heartbeat node id");
  }
  const Cia402DriveConfig& config = drive.config();
  if (config.master_node_id != 0 && config.master_node_id != options_.heartbeat_node_id) {
    throw std::invalid_argument("CanopenNetwork::AddDrive: drive " + std::to_string(drive.node_id()) +
                                " would supervise the heartbeat of node " +
                                std::to_string(config.master_node_id) + ", but this network produces " +
                                (options_.heartbeat_node_id == 0
                                     ? std::string("none")
                                     : "node " + std::to_string(options_.heartbeat_node_id) + "'s"));
  }
  if (config.master_node_id != 0 && config.master_heartbeat_timeout <= options_.heartbeat_period) {
    throw std::invalid_argument(
        "CanopenNetwork::AddDrive: drive " + std::to_string(drive.node_id()) + " consumer heartbeat time " +
        std::to_string(config.master_heartbeat_timeout.count()) + " ms must exceed the heartbeat period " +
        std::to_string(options_.heartbeat_period.count()) + " ms");
  }
  drive_by_node_[drive.node_id()] = static_cast<std::int8_t>(drive_count_);
  drives_[drive_count_++] = &drive;
}

Cia402Drive* CanopenNetwork::FindDrive(std::uint8_t node_id) const {
  if (node_id > kMaxNodeId || drive_by_node_[node_id] < 0) return nullptr;
  return drives_[static_cast<std::size_t>(drive_by_node_[node_id])];
}

DriverStatus CanopenNetwork::Nmt(NmtCommand command, std::uint8_t node_id) {
  return nmt_.Send(command, node_id);
}

bool CanopenNetwork::Dispatch(const hal::CanFrame& frame) {
  if (frame.error || frame.extended) return false;
  Cia402Drive* drive = FindDrive(static_cast<std::uint8_t>(frame.id & 0x7F));
  return drive != nullptr && drive->OnFrame(frame);
}

void CanopenNetwork::KeepHeartbeat(SdoClient& sdo) {
  if (!heartbeat_) return;
  // A quarter of the period: the heartbeat leaves at most that late while the client waits.
  const auto interval =
      std::max(std::chrono::microseconds(1000),
               std::chrono::duration_cast<std::chrono::microseconds>(heartbeat_->period()) / 4);
  sdo.SetWaitHandler([this](hal::TimePoint now) { (void)heartbeat_->Poll(now); }, interval);
}

DriverStatus CanopenNetwork::ConfigureDrives(const hal::Clock& clock, SdoClientOptions options) {
  for (std::size_t i = 0; i < drive_count_; ++i) {
    SdoClient sdo(bus_, clock, drives_[i]->node_id(), options);
    sdo.SetUnmatchedFrameHandler([this](const hal::CanFrame& frame) { (void)Dispatch(frame); });
    KeepHeartbeat(sdo);
    const DriverStatus status = drives_[i]->Configure(sdo);
    if (!status.ok()) return status;
  }
  return DriverStatus::Ok();
}

DriverStatus CanopenNetwork::ReleaseDrives(const hal::Clock& clock, SdoClientOptions options) {
  DriverStatus first;
  for (std::size_t i = 0; i < drive_count_; ++i) {
    SdoClient sdo(bus_, clock, drives_[i]->node_id(), options);
    sdo.SetUnmatchedFrameHandler([this](const hal::CanFrame& frame) { (void)Dispatch(frame); });
    KeepHeartbeat(sdo);
    const DriverStatus status = drives_[i]->Release(sdo);
    if (!status.ok() && first.ok()) first = status;
  }
  return first;
}

DriverStatus CanopenNetwork::StartDrives(hal::TimePoint now) {
  for (std::size_t i = 0; i < drive_count_; ++i) {
    const DriverStatus status = nmt_.Send(NmtCommand::kStart, drives_[i]->node_id());
    if (!status.ok()) return status;
    drives_[i]->StartSupervision(now);
  }
  return DriverStatus::Ok();
}

PollSummary CanopenNetwork::Poll(hal::TimePoint now) {
  PollSummary summary;
  hal::CanFrame frame;
  while (summary.frames < options_.max_frames_per_poll) {
    const hal::HalStatus status = bus_.Receive(frame, std::chrono::microseconds(0));
    if (status.code() == hal::HalCode::kTimeout) break;
    if (!status.ok()) {
      summary.receive_status = status;
      if (status.code() == hal::HalCode::kMalformed) {  // a bad datagram: dropped, counts against the budget
        ++summary.frames;
        continue;
      }
      break;
    }
    ++summary.frames;
    if (frame.error) {
      ++summary.error_frames;
      continue;
    }
    if (!Dispatch(frame)) ++summary.unknown_frames;
  }
  summary.budget_exhausted = summary.frames >= options_.max_frames_per_poll;
  for (std::size_t i = 0; i < drive_count_; ++i) drives_[i]->Update(now);
  return summary;
}

DriverStatus CanopenNetwork::SendRpdos() {
  DriverStatus first;
  for (std::size_t i = 0; i < drive_count_; ++i) {
    const hal::HalStatus status = bus_.Send(drives_[i]->PrepareRpdo());
    if (!status.ok() && first.ok()) first = DriverStatus::FromHal(status, "RPDO send");
  }
  return first;
}

DriverStatus CanopenNetwork::SendSync() { return sync_.Send(); }

DriverStatus CanopenNetwork::SendHeartbeat(hal::TimePoint now) {
  return heartbeat_ ? heartbeat_->Poll(now) : DriverStatus::Ok();
}

bool CanopenNetwork::AnyFault() const {
  if (bus_.State() == hal::CanBusState::kBusOff) return true;
  for (std::size_t i = 0; i < drive_count_; ++i) {
    if (drives_[i]->faulted()) return true;
  }
  return false;
}

}  // namespace ioct::drivers
