#pragma once
/// @file The service loop of ioct-hostd against a live microscope and a motion controller
/// (docs/host_service.md "Live mode"): the NavigationSession on the real devices (ReceiverMicroscopeSource,
/// ControllerRobotLink) with the operator API as its operator (OperatorApiLink) and the Approver holding
/// the key shared with the controller. A navigation thread runs one navigation per start_navigation
/// command; the service loop (ioct-hostd's main thread) answers the commands, publishes the state and
/// watches for the ways a motion must be stopped: the operator's abort, the operator's connection lost
/// while the robot moves (the client whose approval it executes, else the one that started it) and
/// SIGTERM (Stop). Each sends the controller's Abort at once (ControllerRobotLink::Abort from the loop's
/// thread; its Execute then ends) and aborts the navigation at its next state. One log line per state
/// change (NavigationSession::set_log_sink) and per command.
///
/// Frames and units: V = volume frame (um, optical depth); R = robot base (um); host steady clock, ns.

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "ioct/host/service/approval.h"
#include "ioct/host/service/controller_robot_link.h"
#include "ioct/host/service/hostd_config.h"
#include "ioct/host/service/navigation_session.h"
#include "ioct/host/service/operator_api_link.h"
#include "ioct/host/service/receiver_microscope_source.h"
#include "ioct/v1/operator.pb.h"

namespace ioct::host::service {

class LiveService {
 public:
  /// Needs config.microscope, config.controller and the approval key (config.approval.key_file). Listens
  /// for the microscope, loads the models, tries the controller once (a controller not up yet is tried
  /// again at each start_navigation) and starts the navigation thread. `log`: one line per event (any
  /// thread); `wake`: the service loop has something to publish (any thread). Throws
  /// std::invalid_argument naming the key for what cannot start (an endpoint that cannot be bound, a
  /// model, the key).
  LiveService(const HostdConfig& config, std::function<void(const std::string&)> log,
              std::function<void()> wake);
  /// Stop("ioct-hostd stopping") and joins the navigation thread.
  ~LiveService();
  LiveService(const LiveService&) = delete;
  LiveService& operator=(const LiveService&) = delete;

  /// Answers `command` from client `client_id` at `peer`; `changed` is set when the state changed.
  ioct::v1::CommandReply Handle(const ioct::v1::OperatorCommand& command, std::uint64_t client_id,
                                const std::string& peer, bool* changed);
  /// Called by the loop every round: `connected(id)` says whether operator client `id` is still there.
  /// The motion's operator gone while the robot moves: Abort.
  void Watch(const std::function<bool(std::uint64_t)>& connected);
  /// Ends the service: Abort when the robot moves, the navigation aborted, no new one started.
  void Stop(const std::string& why);

  /// The state to publish now.
  const ioct::v1::ServiceState& NextState(std::int64_t host_ns);
  const std::string& microscope_endpoint() const { return microscope_endpoint_; }
  bool navigating() const;

 private:
  void NavigationThread();
  void AbortMotion(const std::string& reason);
  void Log(const std::string& line) const;

  std::function<void(const std::string&)> log_;
  std::function<void()> wake_;
  std::string microscope_endpoint_;
  std::string controller_endpoint_;
  std::unique_ptr<ControllerRobotLink> robot_;
  std::unique_ptr<ReceiverMicroscopeSource> microscope_;
  std::unique_ptr<NavigationSession> session_;
  std::unique_ptr<OperatorApiLink> link_;
  std::unique_ptr<Approver> approver_;
  ioct::v1::ServiceState state_;

  mutable std::mutex mutex_;  // guards everything below
  std::condition_variable start_;
  std::optional<std::string> start_detail_;  ///< a start_navigation waiting for the navigation thread
  bool running_ = false;                     ///< a navigation runs
  bool stopping_ = false;
  std::uint64_t starter_client_ = 0;  ///< the client that started the running navigation
  std::uint64_t motion_client_ = 0;   ///< the client whose approval the robot executes (0: none yet)
  bool lost_abort_sent_ = false;      ///< the operator-lost Abort of this navigation was sent
  std::string last_result_;
  std::thread thread_;
};

}  // namespace ioct::host::service
