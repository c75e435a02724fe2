#pragma once
/// @file The host service's RobotLink (devices.h) over the motion controller's link (ControllerClient,
/// host/controller_client.h, motion.proto): the tip the controller's encoders report, the approval scope
/// of its latest state, approved plans sent and waited for, Abort. Used by the demo's process bench and by
/// ioct-hostd against a real controller.
/// Threads: Execute runs on the navigation's thread; Abort, executing() and the state accessors may be
/// called from any other thread meanwhile (the operator's abort, SIGTERM): an Abort sent while a plan
/// runs ends that Execute as soon as the controller reports it idle.
///
/// Frames and units: R = robot base (um, motion.proto); times std::chrono.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>

#include "ioct/host/controller_client.h"
#include "ioct/host/service/devices.h"
#include "ioct/proto/status.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::host::service {

/// Options of ControllerRobotLink. Validate() throws std::invalid_argument naming the field.
struct ControllerRobotLinkOptions {
  ioct::host::ControllerClientOptions client;
  /// A plan's motion must end within this after it was sent, [1, 3600000] ms; otherwise Execute gives
  /// up with may_be_moving (the caller sends Abort).
  std::chrono::milliseconds motion_timeout{120000};
  /// Waited after a motion ended before it counts as ended (volumes imaged after it), [0, 10000] ms: the
  /// robot settles (the drive simulator redraws its unseen error at rest).
  std::chrono::milliseconds settle{100};
  void Validate() const;
};

/// Thread-safe (see the file comment).
class ControllerRobotLink final : public RobotLink {
 public:
  /// Does not connect (Connect()). Throws std::invalid_argument for invalid options.
  explicit ControllerRobotLink(const ControllerRobotLinkOptions& options);

  /// Connects to the controller (dropping an earlier session first). The link error otherwise.
  ioct::proto::LinkStatus Connect();
  /// Ends the session (the controller serves one host at a time: a reconnect waits until it saw this).
  void Disconnect();
  /// The client of the current session; null before Connect() or after Disconnect().
  std::shared_ptr<ioct::host::ControllerClient> client() const;
  /// Ok while a session is up; why not otherwise.
  ioct::proto::LinkStatus link_status() const;

  /// The controller's latest state (a default one before the first).
  ioct::v1::ControllerState LatestState() const;
  /// True while Execute waits for a plan's motion.
  bool executing() const { return executing_.load(); }
  /// When the last successful motion ended (after the settle time); the epoch before the first.
  std::chrono::steady_clock::time_point last_motion_end() const;

  Eigen::Vector3d MeasuredTip_R() override;
  /// From the latest ControllerState (its approval_nonce and controller_time_ns).
  ioct::proto::ApprovalScope ApprovalScopeFor(std::chrono::nanoseconds validity) override;
  /// Sends the plan and waits for its end: completed (plans_completed grew and the controller is idle),
  /// a fault, a Reject of the plan, an Abort sent meanwhile (Abort()) once the controller is idle, or
  /// the motion timeout. may_be_moving on a timeout or a lost link after the plan was sent.
  ExecutionResult Execute(const ioct::v1::Plan& plan) override;
  /// ControllerClient::SendAbort; not sent without a session.
  AbortStatus Abort(const std::string& reason) override;

 private:
  ControllerRobotLinkOptions options_;
  mutable std::mutex mutex_;  // guards client_, last_motion_end_, abort_reason_
  std::shared_ptr<ioct::host::ControllerClient> client_;
  std::chrono::steady_clock::time_point last_motion_end_{};
  std::string abort_reason_;
  std::atomic<std::uint64_t> aborts_sent_{0};
  std::atomic<bool> executing_{false};
};

/// The controller's faults as one line: "CODE (node N): message; ...".
std::string DescribeFaults(const ioct::v1::ControllerState& state);

}  // namespace ioct::host::service
