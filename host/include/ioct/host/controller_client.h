#pragma once
/// @file Host side of the motion link (proto/ioct/v1/motion.proto, docs/protocol.md): connects to the
/// controller, exchanges Hello (role HOST), sends heartbeats at a fixed period from its own thread,
/// keeps the latest ControllerState and the Rejects and Acks it received, sends Plans and Aborts, and the
/// operator's authenticated fault reset (ioct/proto/fault_reset.h, docs/safety.md).
///
/// Frames and units: as motion.proto (robot frame R, um). Time: std::chrono.

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "ioct/proto/approval_token.h"
#include "ioct/proto/connection.h"
#include "ioct/proto/heartbeat.h"
#include "ioct/proto/status.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::host {

/// Options of the client. Aggregate; Validate() throws std::invalid_argument naming the field.
struct ControllerClientOptions {
  std::string endpoint = "tcp:127.0.0.1:7301";      ///< controller's listener
  std::string name = "ioct-host";                   ///< Hello.name
  std::chrono::milliseconds heartbeat_period{50};   ///< [1, 10000] ms; below the controller's timeout
  std::chrono::milliseconds connect_timeout{2000};  ///< [1, 60000] ms, Hello exchange included
  void Validate() const;
};

/// The client. Thread-safe: Send*/accessors may be called from any thread while its thread runs.
class ControllerClient {
 public:
  /// Connects, sends Hello, waits for the controller's Hello (role CONTROLLER, same protocol version),
  /// then starts the heartbeat/receive thread. Returns the link error otherwise. Throws only on invalid
  /// options.
  static proto::LinkResult<std::unique_ptr<ControllerClient>> Connect(const ControllerClientOptions& options);
  ~ControllerClient();
  ControllerClient(const ControllerClient&) = delete;
  ControllerClient& operator=(const ControllerClient&) = delete;

  /// Sends a plan (approval token already set).
  proto::LinkStatus SendPlan(const ioct::v1::Plan& plan);
  /// Sends an Abort with `reason` (the controller answers with an Ack; see acks()).
  proto::LinkStatus SendAbort(const std::string& reason);
  /// The operator's deliberate fault reset: signs the latest state's fault_reset_challenge with `key`,
  /// sends it and waits for the controller's answer. Ok on its Ack: the latched faults are cleared and the
  /// drives are enabling; no plan restarts (wait for ENABLED before sending a new one). kInvalid with the
  /// controller's reason on a Reject (wrong key, stale challenge, E-stop still pressed, queue full);
  /// kProtocol when no state (so no challenge) has arrived yet; kTimeout after `timeout`.
  proto::LinkStatus ResetFaults(const proto::ApprovalKey& key, const std::string& reason,
                                std::chrono::milliseconds timeout);

  /// The latest ControllerState, if any arrived.
  std::optional<ioct::v1::ControllerState> latest_state() const;
  /// Number of ControllerState messages received so far.
  std::uint64_t states_received() const;
  /// Rejects received so far (oldest first).
  std::vector<ioct::v1::Reject> rejects() const;
  /// Acks (answers to Abort and FaultReset) received so far (oldest first).
  std::vector<ioct::v1::Ack> acks() const;

  /// Waits until `predicate(state)` holds for a received state, a Reject of plan `plan_id` has arrived (also
  /// before this call, e.g. between SendPlan and here; returned
  /// as kInvalid with its text), the link fails, or `timeout` passes (kTimeout).
  proto::LinkStatus WaitForState(const std::function<bool(const ioct::v1::ControllerState&)>& predicate,
                                 std::uint64_t plan_id, std::chrono::milliseconds timeout);

  /// Ok while the link is up; the failure that ended it otherwise.
  proto::LinkStatus link_status() const;
  const std::string& controller_name() const { return controller_name_; }

 private:
  ControllerClient(proto::Connection connection, const ControllerClientOptions& options, std::string name);
  void Run();
  proto::LinkStatus SendLocked(const ioct::v1::HostToController& message);

  proto::Connection connection_;
  ControllerClientOptions options_;
  std::string controller_name_;
  mutable std::mutex mutex_;  // guards everything below and Send on connection_
  std::condition_variable changed_;
  std::optional<ioct::v1::ControllerState> state_;
  std::uint64_t states_received_ = 0;
  std::vector<ioct::v1::Reject> rejects_;
  std::vector<ioct::v1::Ack> acks_;
  proto::LinkStatus link_status_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace ioct::host
