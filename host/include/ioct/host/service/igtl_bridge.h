#pragma once
/// @file The 3D Slicer bridge of ioct-hostd (issue 15, docs/slicer.md): what the service has, as
/// OpenIGTLink messages, and what a Slicer sends back, as operator commands.
///
/// Sent (header version 1; the latest of each at once to a client that connects, then every update):
///   IMAGE     `Volume`            each complete volume (its own sample type, downsampled by
///                                 image_downsample), geometry as igtl_volume_image.h
///   TRANSFORM `NeedleTipToVolume` X_SN of each volume's pose (when the pose is ok)
///   STATUS    `NeedlePose`        each volume's pose code (1 = OK; 4 = not found, with the code's name)
///   POINT     `Target`            the selected target (no element once it is cleared)
///   STRING    `WorkflowState`     the workflow state's name, on every change
///   STRING    `ServiceFault`      each fault of the service, "CODE: message"
///   STATUS    `CommandReply`      to the sender only: the outcome of its command (subcode = command id)
/// and, from a navigation (igtl_navigation_publisher.h; ioct-hostd's replay has none of them):
///   POLYDATA  `Plan`              the plan shown for approval, one polyline in RAS mm (none: no points)
///   TRANSFORM `RobotToVolume`     X_SR of the registration that plan was made with
///   STRING    `SafetyVerdict`     the safety checks' verdict on it, "plan ID (STAGE): accepted" or why not
///   STRING    `NavigationResult`  how a navigation ended, "done: ..." or "aborted: ..."
///
/// Received: a POINT named `Target` (device name, or an element's name; RAS mm) becomes a select_target
/// command, as if the operator had picked that point; a STRING on device `Command` becomes the command it
/// names ("abort REASON", "reject_plan ID [REASON]", "approve_plan ID") when string_commands lists it,
/// and is refused otherwise (approval is not listed by default). Other messages are ignored.
///
/// Threads: PublishVolume() from the acquisition thread (returns at once: the IMAGE is made on the
/// bridge's own thread, and a volume still waiting is replaced by a newer one); PublishState(),
/// TakeCommands() and Answer() from the service loop. The server thread owns the sockets.
///
/// Frames and units: V (um) in the service, S (RAS, mm) on the wire; igtl_volume_image.h.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "ioct/host/service/igtl_server.h"
#include "ioct/host/volume.h"
#include "ioct/v1/operator.pb.h"

namespace ioct::host::service::igtl {

/// The STRING commands string_commands may list.
inline constexpr const char* kStringCommands[] = {"abort", "reject_plan", "approve_plan"};

/// Options of IgtlBridge. Aggregate with defaults; Validate() throws std::invalid_argument.
struct IgtlBridgeOptions {
  IgtlServerOptions server;
  int image_downsample = 1;                  ///< [1, 16]; 1: every voxel
  std::vector<std::string> string_commands;  ///< of kStringCommands; empty: none
  void Validate() const;
};

/// A command that arrived over OpenIGTLink, to be handled like the operator API's.
struct IgtlCommand {
  std::uint64_t client_id = 0;
  std::string peer;  ///< for the log: "igtl CLIENT_ADDRESS"
  ioct::v1::OperatorCommand command;
};

/// The bridge.
class IgtlBridge {
 public:
  /// Starts the server (throws as IgtlServer does) and the IMAGE thread. `log` (may be empty): the
  /// server's lines and one per message refused. `wake` (may be empty): called when commands wait.
  IgtlBridge(const IgtlBridgeOptions& options, std::function<void(const std::string&)> log,
             std::function<void()> wake);
  ~IgtlBridge();
  IgtlBridge(const IgtlBridge&) = delete;
  IgtlBridge& operator=(const IgtlBridge&) = delete;

  std::string endpoint() const { return server_->endpoint(); }
  const IgtlServer& server() const { return *server_; }

  /// A complete volume `volume_id`, completed at `unix_ns` (the IMAGE's and its pose's timestamp).
  /// Returns at once; the bridge keeps `volume` until its IMAGE is sent to every client.
  void PublishVolume(std::shared_ptr<const ioct::host::Volume> volume, std::uint64_t volume_id,
                     std::int64_t unix_ns);
  /// The service's state: sends what changed since the last call.
  void PublishState(const ioct::v1::ServiceState& state);
  /// The plan shown for approval: POLYDATA `Plan`, one polyline through `path_V_um` (V, um); no points
  /// (an empty plan) clears it.
  void PublishPlan(const std::vector<Eigen::Vector3d>& path_V_um);
  /// The online registration X_GR (p_G = X_GR * p_R, um): TRANSFORM `RobotToVolume` (igtl_volume_image.h).
  void PublishRobotToVolume(const Eigen::Isometry3d& X_GR);
  /// STRING `SafetyVerdict`: `text`, e.g. "plan 3 (t_A): accepted".
  void PublishSafetyVerdict(const std::string& text);
  /// STRING `NavigationResult`: `text`, e.g. "done: ..." or "aborted: plan refused: ...".
  void PublishNavigationResult(const std::string& text);
  /// Waits until the IMAGE of the last volume is made and everything published so far is written to the
  /// clients connected, at most `timeout`; true when it was (IgtlServer::Drain). For a process about to
  /// exit. Thread-safe.
  [[nodiscard]] bool Drain(std::chrono::milliseconds timeout);

  /// Moves the commands received since the last call into `commands` (appended); answers the messages
  /// that cannot become one (a STRING command not allowed or not understood) itself.
  void TakeCommands(std::vector<IgtlCommand>* commands);
  /// Sends the outcome of `command` to its client (STATUS `CommandReply`).
  void Answer(const IgtlCommand& command, const ioct::v1::CommandReply& reply);

  /// IMAGEs made so far, and volumes replaced before their IMAGE was made (a slow encoder). Thread-safe.
  std::uint64_t images_sent() const;
  std::uint64_t volumes_skipped() const;

 private:
  void EncodeImages();
  std::uint64_t TimestampOf(std::uint64_t volume_id) const;
  void Refuse(std::uint64_t client_id, const std::string& peer, std::uint16_t code, const std::string& name,
              const std::string& message);
  void Log(const std::string& line) const;

  IgtlBridgeOptions options_;
  std::function<void(const std::string&)> log_;
  std::unique_ptr<IgtlServer> server_;

  // The IMAGE thread's input.
  struct PendingVolume {
    std::shared_ptr<const ioct::host::Volume> volume;
    std::uint64_t volume_id = 0;
    std::int64_t unix_ns = 0;
  };
  mutable std::mutex mutex_;  // guards what follows
  std::condition_variable volume_ready_;
  std::optional<PendingVolume> pending_;
  bool stopping_ = false;
  bool encoding_ = false;  // the IMAGE thread is making an IMAGE
  std::condition_variable image_done_;
  std::map<std::uint64_t, std::int64_t> volume_unix_ns_;  // the last few volumes' completion times
  std::uint64_t images_sent_ = 0;
  std::uint64_t volumes_skipped_ = 0;
  bool image_error_logged_ = false;  // the IMAGE thread's: a volume it cannot make an IMAGE of, logged once

  // The service loop's view of what was sent.
  std::uint64_t sent_pose_volume_id_ = 0;
  std::optional<std::string> sent_workflow_state_;
  std::optional<std::string> sent_target_;  // the target as sent ("" for none)
  std::int64_t sent_fault_host_ns_ = -1;
  std::uint64_t next_command_id_ = 1;

  std::thread thread_;
};

}  // namespace ioct::host::service::igtl
