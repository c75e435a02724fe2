#pragma once
/// @file HostLink: the controller's non-real-time communication thread. Serves one host at a time over
/// the link library (ioct::proto::Connection, length-delimited HostToController / ControllerToHost,
/// kMaxMotionMessageBytes): sends Hello first and expects the host's Hello (role HOST, our protocol
/// version) before anything else; checks every Plan with PlanAcceptor and hands accepted plans,
/// heartbeats and aborts to the cyclic thread through the command queue; sends every StateSnapshot the
/// cyclic thread publishes as ControllerState and every refusal as a Reject. A second host that connects
/// meanwhile gets a Reject (BUSY) and is closed. Bad bytes or a protocol violation get a Reject and a
/// closed connection; the controller keeps serving the next host. A connection that has not completed
/// its Hello within kHelloDeadline is closed, so a silent client cannot lock the real host out.
///
/// Abort takes its own path (ControllerChannels::aborts, never dropped) and is answered with an Ack. A
/// FaultReset is verified here (ioct/proto/fault_reset.h: the current challenge, signed with the approval
/// key); a stale or replayed one gets Reject REPLAY, a bad signature Reject NOT_APPROVED, both naming the
/// reason; a valid one retires the challenge and goes to the cyclic thread, whose answer (Ack, or Reject
/// FAULT when the E-stop is still pressed) is forwarded. Every ControllerState carries the challenge.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>

#include "ioct/firmware/controller_channels.h"
#include "ioct/firmware/controller_config.h"
#include "ioct/firmware/plan_acceptance.h"
#include "ioct/proto/connection.h"
#include "ioct/proto/fault_reset.h"
#include "ioct/proto/motion_validation.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::firmware {

/// How long a new connection may take to complete its Hello.
inline constexpr std::chrono::milliseconds kHelloDeadline{1000};

/// Thread safety: Run() on one thread (the communication thread); the channels are the only state it
/// shares with the cyclic thread.
class HostLink {
 public:
  /// `config` must be Validate()d (copied); `channels` must outlive the link.
  HostLink(ioct::proto::Listener listener, const ControllerConfig& config, ioct::proto::ApprovalKey key,
           ControllerChannels& channels);

  /// Accepts and serves hosts until `stop` is true (checked every few milliseconds).
  void Run(const std::atomic<bool>& stop);

  const ioct::proto::Endpoint& endpoint() const { return listener_.endpoint(); }
  std::uint64_t plans_accepted() const { return plans_accepted_; }

 private:
  void Serve(ioct::proto::Connection& connection, const std::atomic<bool>& stop);
  /// Handles one received message; false when the connection must be closed.
  bool Handle(ioct::proto::Connection& connection, const ioct::v1::HostToController& message);
  /// Sends pending states and events to the host (or logs them when `connection` is null).
  bool Forward(ioct::proto::Connection* connection);
  void SendReject(ioct::proto::Connection& connection, ioct::v1::RejectCode code, const std::string& message,
                  std::uint64_t plan_id = 0);
  /// Queues command_ as `kind`, stamped with the aborts counted so far.
  bool PushCommand(HostCommand::Kind kind);
  void HandleAbort(ioct::proto::Connection& connection, const ioct::v1::Abort& abort);
  void HandleFaultReset(ioct::proto::Connection& connection, const ioct::v1::FaultReset& reset);
  void RefuseExtraHosts();

  ioct::proto::Listener listener_;
  ControllerConfig config_;
  ioct::proto::ApprovalKey key_;
  PlanAcceptor acceptor_;
  ioct::proto::FaultResetChallenges challenges_;
  ControllerChannels& channels_;
  HostCommand command_;  // reused: large (a whole plan)
  /// The cyclic loop's time of the latest state forwarded: plans' approval expiry is checked against it,
  /// the clock the host saw in ControllerState.controller_time_ns.
  TimePoint latest_state_time_{};
  bool hello_seen_ = false;
  ioct::proto::HeartbeatSequence heartbeats_;
  std::uint64_t plans_accepted_ = 0;
  OperatingState last_logged_state_ = OperatingState::kDisabled;
  bool logged_any_state_ = false;
};

}  // namespace ioct::firmware
