#pragma once
/// @file MotionClient: the host side of the host <-> controller link, as small as it can be: connects,
/// exchanges Hello (role HOST), sends signed Plans, Aborts, fault resets and Heartbeats at a fixed period,
/// and receives ControllerState / Reject / Ack. Used by ioct-motion-client and the controller integration
/// test. PlanFromJson builds a Plan from the JSON the tool reads (docs/controller.md, "Motion client").
///
/// Frames and units: points p_R (robot frame R), um; speeds um/s; accelerations um/s^2.

#include <chrono>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "ioct/proto/approval_token.h"
#include "ioct/proto/connection.h"
#include "ioct/proto/heartbeat.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::tools {

/// Thread safety: one thread.
class MotionClient {
 public:
  /// Connects and exchanges Hello within `timeout`; kProtocol / kVersion when the peer is not a
  /// controller of our protocol version, or when it answers with a Reject (message says why).
  static proto::LinkResult<MotionClient> Connect(const proto::Endpoint& endpoint,
                                                 std::chrono::milliseconds timeout,
                                                 std::chrono::milliseconds heartbeat_period);

  proto::LinkStatus SendPlan(const ioct::v1::Plan& plan);
  proto::LinkStatus SendAbort(const std::string& reason);
  /// The operator's fault reset: the last state's fault_reset_challenge signed with `key`
  /// (ioct/proto/fault_reset.h). The controller answers with an Ack or a Reject carrying that challenge.
  /// kProtocol before the first state (no challenge to answer).
  proto::LinkStatus SendFaultReset(const proto::ApprovalKey& key, const std::string& reason);
  /// Waits up to `timeout` for the next message, sending heartbeats meanwhile when they are due (and
  /// enabled). kTimeout when none came.
  proto::LinkStatus Receive(ioct::v1::ControllerToHost* message, std::chrono::milliseconds timeout);
  /// Stops (or restarts) sending heartbeats: simulates a host that hangs.
  void set_heartbeats_enabled(bool enabled) { heartbeats_enabled_ = enabled; }
  /// The last ControllerState received (empty before the first).
  const ioct::v1::ControllerState& last_state() const { return last_state_; }
  bool has_state() const { return has_state_; }
  void Close() { connection_.Close(); }

 private:
  MotionClient(proto::Connection connection, std::chrono::milliseconds heartbeat_period)
      : connection_(std::move(connection)), heartbeats_(heartbeat_period) {}
  proto::LinkStatus SendDueHeartbeat();
  proto::Connection connection_;
  proto::HeartbeatSender heartbeats_;
  bool heartbeats_enabled_ = true;
  ioct::v1::ControllerState last_state_;
  bool has_state_ = false;
};

/// Builds a Plan from JSON: {"plan_id": N, "segments": [{"phase": "FREE_SPACE", "end_R_um": [x, y, z],
/// "start_R_um": [...] (optional: defaults to the previous end, for the first to `current_R_um`),
/// "max_speed_um_per_s": v, "max_accel_um_per_s2": a, "contact_arc_length_um": s (optional, default
/// -1: none), "contact_speed_um_per_s": v (optional), "hold_duration_ms": t (HOLD)}, ...]}.
/// Sequence numbers 1, 2, ... Throws std::invalid_argument naming the key when malformed.
ioct::v1::Plan PlanFromJson(const nlohmann::json& json, const ioct::v1::Point3Um& current_R_um);

}  // namespace ioct::tools
