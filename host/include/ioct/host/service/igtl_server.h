#pragma once
/// @file The OpenIGTLink server of ioct-hostd (docs/slicer.md): listens on a TCP endpoint (3D Slicer's
/// OpenIGTLinkIF connects to it as a client), keeps the latest message of every (type, device name) and
/// sends them to a client as soon as it connects, then every message published.
///
/// Never blocks a publisher: Publish() and SendTo() queue an immutable, shared message and return; one
/// server thread owns the sockets and writes without blocking. Each client has a send queue bounded in
/// bytes. IMAGEs are coalesced per client: a newer IMAGE replaces one of the same device not yet started
/// (a client that reads slower than volumes come gets the newest volume, not a backlog). A client whose
/// queue would pass the bound, or that takes no byte for stall_timeout while messages wait, is dropped
/// with a log line, and the others go on. Received messages are checked (header version 1 or 2, body size
/// bound, CRC-64) before anything else; a bad one closes its client with a log line. Good ones are handed out
/// by TakeReceived() with their content (a version 2 body's extended header and metadata removed).

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "ioct/host/service/igtl_messages.h"

namespace ioct::host::service::igtl {

/// Options of IgtlServer. Aggregate with defaults; Validate() throws std::invalid_argument.
struct IgtlServerOptions {
  std::string endpoint = "tcp:127.0.0.1:18944";   ///< "tcp:HOST:PORT"; port 0: any free port (endpoint())
  int max_clients = 4;                            ///< [1, 64]; one more is closed at once (logged)
  std::size_t max_queued_bytes = 512u << 20;      ///< unsent bytes per client, [1 MiB, 16 GiB]
  std::size_t max_receive_body_bytes = 1u << 20;  ///< a received body, [1 KiB, 64 MiB]
  std::chrono::milliseconds stall_timeout{
      2000};  ///< no byte taken this long with data waiting: dropped; [100, 60000]
  void Validate() const;
};

/// A received message that passed the checks.
struct Received {
  std::uint64_t client_id = 0;  ///< for SendTo()
  std::string peer;             ///< the client's address, for logs
  Header header;
  std::vector<std::uint8_t> content;  ///< MessageContent() of the body
};

/// The server.
class IgtlServer {
 public:
  /// Binds, listens and starts the server thread. Throws std::invalid_argument for invalid options and
  /// std::runtime_error naming the endpoint when it cannot listen. `log` (may be empty; called from the
  /// server thread): one line per client connected, refused, dropped or gone. `on_receive` (may be empty;
  /// server thread): called after a message was queued for TakeReceived().
  IgtlServer(const IgtlServerOptions& options, std::function<void(const std::string&)> log,
             std::function<void()> on_receive);
  /// Stops the thread and closes every connection.
  ~IgtlServer();
  IgtlServer(const IgtlServer&) = delete;
  IgtlServer& operator=(const IgtlServer&) = delete;

  /// The bound endpoint (with the real port when 0 was asked for).
  std::string endpoint() const { return endpoint_; }

  /// Queues `message` for every client and keeps it as the latest of its (type, device name) for clients
  /// that connect later. Thread-safe; does not block on the network.
  void Publish(std::shared_ptr<const OutgoingMessage> message);
  /// Queues `message` for one client (nothing when it has gone). Thread-safe; does not block.
  void SendTo(std::uint64_t client_id, std::shared_ptr<const OutgoingMessage> message);
  /// Moves the messages received since the last call into `received` (appended, in arrival order).
  /// Thread-safe.
  void TakeReceived(std::vector<Received>* received);

  /// Waits until every message published or sent so far has been written to the clients connected (their
  /// sockets took it), at most `timeout`; true when it was. For a process about to exit. Thread-safe.
  [[nodiscard]] bool Drain(std::chrono::milliseconds timeout);

  /// Clients connected now. Thread-safe.
  int client_count() const;
  /// IMAGEs replaced by a newer one before they were sent, over all clients. Thread-safe.
  std::uint64_t images_coalesced() const;
  /// Clients dropped so far (slow, bad bytes). Thread-safe.
  std::uint64_t clients_dropped() const;

 private:
  struct Client;
  struct Sockets;
  void Run();
  void Accept(std::vector<std::unique_ptr<Client>>* accepted);
  // False when the client must go (`why`; `fault`: dropped for a fault, not an orderly close).
  bool Read(Client* client, std::string* why, bool* fault);
  bool Write(Client* client, std::string* why);
  bool Enqueue(Client* client, std::shared_ptr<const OutgoingMessage> message, std::string* why);
  void Log(const std::string& line) const;

  IgtlServerOptions options_;
  std::function<void(const std::string&)> log_;
  std::function<void()> on_receive_;
  std::string endpoint_;
  std::unique_ptr<Sockets> sockets_;  // listener, clients, wake pipe: the server thread's after start

  mutable std::mutex mutex_;  // guards what follows
  bool stopping_ = false;
  std::vector<std::shared_ptr<const OutgoingMessage>>
      latest_;  // one per (type, device), first-published order
  std::vector<std::pair<std::uint64_t, std::shared_ptr<const OutgoingMessage>>> pending_;  // 0: every client
  std::vector<Received> received_;
  int client_count_ = 0;
  std::uint64_t clients_dropped_ = 0;
  std::uint64_t images_coalesced_ = 0;
  bool queues_empty_ = true;  // as of the server thread's last pass, with nothing pending since
  std::condition_variable drained_;

  std::thread thread_;
};

}  // namespace ioct::host::service::igtl
