#pragma once
/// @file The host service's side of the operator API (proto/ioct/v1/operator.proto, docs/host_service.md
/// "Operator API"): listens on the operator endpoint, accepts up to max_clients clients at once (the
/// console, a demo, a 3D Slicer bridge and a test may all watch; commands from any of them are taken in
/// arrival order), streams the service's state to every client, and hands each client's commands to the
/// service's loop, which answers every one of them through Reply().
///
/// Threads: one server thread owns the listener and every connection (accepting, reading, writing); the
/// service's loop talks to it only through PublishState(), Reply() and WaitForCommands(), which are
/// thread-safe. A client that sends something other than Hello first, another protocol version, bytes
/// that do not parse, a command over 64 KiB, or that does not read what it is sent (more than
/// max_queued_replies replies waiting, or a send that does not finish within send_timeout), is logged and
/// dropped; the server and the other clients go on. States are coalesced per client: a slow client gets
/// the newest state, not a backlog.

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "ioct/v1/operator.pb.h"

namespace ioct::host::service {

/// Options of OperatorServer. Aggregate with defaults; Validate() throws std::invalid_argument.
struct OperatorServerOptions {
  std::string endpoint = "tcp:127.0.0.1:7320";  ///< "tcp:HOST:PORT" (port 0: any free port) or "unix:PATH"
  int max_clients = 4;                          ///< [1, 64]; a client beyond that is closed at once (logged)
  std::chrono::milliseconds hello_timeout{1000};  ///< a client must send Hello within this; [1, 60000] ms
  std::chrono::milliseconds send_timeout{1000};   ///< one message to one client; [1, 60000] ms
  std::size_t max_queued_replies = 64;            ///< per client, [1, 4096]
  std::string name = "ioct-hostd";                ///< our Hello's name
  void Validate() const;
};

/// A command as it arrived, with the client to answer.
struct ReceivedCommand {
  std::uint64_t client_id = 0;  ///< for Reply()
  std::string peer;             ///< the client's address, for logs
  ioct::v1::OperatorCommand command;
};

/// A reply to command `id`: ok when `outcome` is COMMAND_OUTCOME_DONE.
ioct::v1::CommandReply MakeReply(std::uint64_t id, ioct::v1::CommandOutcome outcome,
                                 const std::string& message);
/// The command's name for logs: "select_target", "approve_plan 7", "abort", ..., "empty" without a body.
std::string CommandName(const ioct::v1::OperatorCommand& command);

/// The operator endpoint's server.
class OperatorServer {
 public:
  /// Binds and listens on options.endpoint and starts the server thread. Throws std::invalid_argument for
  /// invalid options and std::runtime_error naming the endpoint when it cannot listen there. `log`
  /// (may be empty; called from the server thread) receives one line per client connected, dropped or
  /// refused.
  OperatorServer(const OperatorServerOptions& options, std::function<void(const std::string&)> log);
  /// Stops the server thread and closes every connection.
  ~OperatorServer();
  OperatorServer(const OperatorServer&) = delete;
  OperatorServer& operator=(const OperatorServer&) = delete;

  /// The bound endpoint (with the real port when 0 was asked for).
  std::string endpoint() const { return endpoint_; }

  /// Sends `state` to every client that completed its Hello (replacing a state not yet sent) and keeps
  /// it for clients that connect later. Thread-safe; does not block on the network.
  void PublishState(const ioct::v1::ServiceState& state);

  /// Queues `reply` for client `client_id` (dropped silently when that client has gone). Thread-safe.
  void Reply(std::uint64_t client_id, const ioct::v1::CommandReply& reply);

  /// Waits up to `timeout` for commands, then moves every queued one into `commands` (appended, in
  /// arrival order). Returns true when it took any. Returns at once (false) after Wake(). Thread-safe.
  bool WaitForCommands(std::chrono::milliseconds timeout, std::vector<ReceivedCommand>* commands);

  /// Makes a waiting WaitForCommands() return now (e.g. on SIGTERM). Thread-safe.
  void Wake();

  /// Clients connected now (Hello done or not). Thread-safe.
  int client_count() const;
  /// Whether client `client_id` (ReceivedCommand::client_id) is still connected. Thread-safe.
  bool client_connected(std::uint64_t client_id) const;
  /// Clients dropped so far for bad bytes, a bad Hello or not reading. Thread-safe.
  std::uint64_t clients_dropped() const;

 private:
  struct Client;
  void Run();
  void AcceptPending();
  // Reads what `client` sent; false when it must be dropped (`why` says why; `orderly`: it closed the
  // connection at a frame boundary, which is no fault).
  bool ReadFrom(Client* client, std::string* why, bool* orderly);
  // Writes what is queued for `client`; false when it must be dropped.
  bool WriteTo(Client* client, std::string* why);
  void Drop(std::size_t n, const std::string& why, bool counted);
  void Log(const std::string& line) const;

  OperatorServerOptions options_;
  std::function<void(const std::string&)> log_;
  std::string endpoint_;
  struct Listening;
  std::unique_ptr<Listening> listening_;  // listener, clients, wake pipe: server thread only after start

  mutable std::mutex mutex_;  // guards everything below
  std::condition_variable commands_ready_;
  std::deque<ReceivedCommand> commands_;
  bool woken_ = false;
  bool stopping_ = false;
  bool has_state_ = false;
  ioct::v1::HostToOperator latest_state_;
  std::uint64_t state_version_ = 0;
  // Replies waiting for the server thread, by client id.
  std::vector<std::pair<std::uint64_t, ioct::v1::HostToOperator>> outgoing_replies_;
  int client_count_ = 0;
  std::set<std::uint64_t> connected_ids_;
  std::uint64_t clients_dropped_ = 0;

  std::thread thread_;
};

}  // namespace ioct::host::service
