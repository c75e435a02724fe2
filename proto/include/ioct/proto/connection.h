#pragma once
/// @file Stream connections (TCP or Unix domain sockets) carrying length-delimited protobuf messages.
/// Endpoints are strings: "tcp:HOST:PORT" (e.g. "tcp:127.0.0.1:7301") or "unix:/path/to/socket".
/// Partial reads and writes are handled; every blocking call takes a timeout. A Connection is used by
/// one thread at a time (sending from one thread while another receives is allowed).

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "ioct/proto/frame_codec.h"
#include "ioct/proto/status.h"

namespace ioct::proto {

/// A parsed endpoint.
struct Endpoint {
  enum class Kind { kTcp, kUnix };
  Kind kind = Kind::kTcp;
  std::string host;         ///< tcp: numeric IPv4/IPv6 address or name
  std::uint16_t port = 0;   ///< tcp: 0 asks the OS for a free port (listeners only)
  std::string path;         ///< unix: filesystem path of the socket

  /// Parses "tcp:HOST:PORT" or "unix:PATH"; kAddress with the accepted forms otherwise.
  static LinkResult<Endpoint> Parse(const std::string& text);
  std::string ToString() const;
};

/// One connected stream socket with its frame decoder. Move-only; closes on destruction.
class Connection {
 public:
  /// Wraps a connected socket fd (takes ownership).
  Connection(int fd, std::size_t max_message_bytes, std::string peer);
  ~Connection();
  Connection(Connection&& other) noexcept;
  Connection& operator=(Connection&& other) noexcept;
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  /// Connects to `endpoint` within `timeout`.
  static LinkResult<Connection> Connect(const Endpoint& endpoint, std::size_t max_message_bytes,
                                        std::chrono::milliseconds timeout);

  /// Frames and writes the whole message (partial writes retried) within `timeout`. kOversize when it is
  /// larger than max_send_bytes() (the receive limit unless set_max_send_bytes() changed it).
  LinkStatus Send(const google::protobuf::MessageLite& message,
                  std::chrono::milliseconds timeout = std::chrono::milliseconds(1000));

  /// Waits up to `timeout` for one complete message and parses it into `message`.
  /// kTimeout leaves any partial frame buffered for the next call. kClosed at a frame boundary,
  /// kTruncated inside a frame, kOversize/kBadPrefix/kParse for bad bytes (then close the connection).
  LinkStatus Receive(google::protobuf::MessageLite* message, std::chrono::milliseconds timeout);

  /// The send limit, for links whose directions differ (the operator API: 64 KiB commands in, 16 MiB
  /// images out). Defaults to the receive limit given at construction.
  void set_max_send_bytes(std::size_t bytes) { max_send_bytes_ = bytes; }
  std::size_t max_send_bytes() const { return max_send_bytes_; }

  /// True when a complete frame is already buffered (Receive will not block).
  bool HasBufferedFrame() const;

  void Close();
  bool is_open() const { return fd_ >= 0; }
  int fd() const { return fd_; }
  const std::string& peer() const { return peer_; }

 private:
  int fd_ = -1;
  std::string peer_;
  std::unique_ptr<FrameDecoder> decoder_;
  std::string payload_;
  std::size_t max_send_bytes_ = 0;
};

/// A listening socket. Move-only; closes (and unlinks a Unix socket path) on destruction.
class Listener {
 public:
  ~Listener();
  Listener(Listener&& other) noexcept;
  Listener& operator=(Listener&& other) noexcept;
  Listener(const Listener&) = delete;
  Listener& operator=(const Listener&) = delete;

  /// Binds and listens. TCP port 0 picks a free port (see endpoint()).
  static LinkResult<Listener> Listen(const Endpoint& endpoint, std::size_t max_message_bytes);

  /// Waits up to `timeout` for a client. kTimeout when none came.
  LinkResult<Connection> Accept(std::chrono::milliseconds timeout);

  /// The bound endpoint (with the real port when 0 was asked for).
  const Endpoint& endpoint() const { return endpoint_; }
  int fd() const { return fd_; }

 private:
  Listener(int fd, Endpoint endpoint, std::size_t max_message_bytes);
  int fd_ = -1;
  Endpoint endpoint_;
  std::size_t max_message_bytes_;
};

}  // namespace ioct::proto
