#include "ioct/proto/connection.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <google/protobuf/message_lite.h>

#include <cerrno>
#include <cstring>
#include <string>

namespace ioct::proto {
namespace {

using Clock = std::chrono::steady_clock;

LinkStatus Errno(const std::string& what) { return {LinkCode::kIo, what + ": " + std::strerror(errno)}; }

int RemainingMs(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left < 0 ? 0 : static_cast<int>(left);
}

// Waits until fd is readable/writable or the deadline passes. kTimeout, kIo or ok.
LinkStatus WaitFor(int fd, short events, Clock::time_point deadline) {
  for (;;) {
    pollfd pfd{fd, events, 0};
    const int n = ::poll(&pfd, 1, RemainingMs(deadline));
    if (n > 0) return LinkStatus::Ok();
    if (n == 0) return {LinkCode::kTimeout, "no progress before the deadline"};
    if (errno != EINTR) return Errno("poll");
  }
}

void SetNonBlocking(int fd) { ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK); }

// Resolves a TCP endpoint to a sockaddr; kAddress when it cannot.
LinkStatus ResolveTcp(const Endpoint& e, bool passive, sockaddr_storage* address, socklen_t* length) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = passive ? AI_PASSIVE : 0;
  addrinfo* result = nullptr;
  const std::string port = std::to_string(e.port);
  const int rc = ::getaddrinfo(e.host.c_str(), port.c_str(), &hints, &result);
  if (rc != 0 || result == nullptr) {
    return {LinkCode::kAddress, "cannot resolve '" + e.host + "': " + ::gai_strerror(rc)};
  }
  std::memcpy(address, result->ai_addr, result->ai_addrlen);
  *length = result->ai_addrlen;
  ::freeaddrinfo(result);
  return LinkStatus::Ok();
}

LinkStatus UnixAddress(const Endpoint& e, sockaddr_storage* address, socklen_t* length) {
  sockaddr_un un{};
  if (e.path.empty() || e.path.size() >= sizeof(un.sun_path)) {
    return {LinkCode::kAddress, "unix socket path must be 1.." + std::to_string(sizeof(un.sun_path) - 1) +
                                    " characters; got " + std::to_string(e.path.size())};
  }
  un.sun_family = AF_UNIX;
  std::memcpy(un.sun_path, e.path.c_str(), e.path.size() + 1);
  std::memcpy(address, &un, sizeof(un));
  *length = sizeof(un);
  return LinkStatus::Ok();
}

LinkStatus Address(const Endpoint& e, bool passive, sockaddr_storage* address, socklen_t* length) {
  return e.kind == Endpoint::Kind::kTcp ? ResolveTcp(e, passive, address, length)
                                        : UnixAddress(e, address, length);
}

}  // namespace

// ---------------------------------------------------------------------------------------------- Endpoint

LinkResult<Endpoint> Endpoint::Parse(const std::string& text) {
  const std::string accepted = "expected 'tcp:HOST:PORT' (e.g. tcp:127.0.0.1:7301) or 'unix:PATH'";
  Endpoint e;
  if (text.rfind("unix:", 0) == 0) {
    e.kind = Kind::kUnix;
    e.path = text.substr(5);
    if (e.path.empty()) return LinkStatus{LinkCode::kAddress, "'" + text + "' has an empty path; " + accepted};
    return e;
  }
  if (text.rfind("tcp:", 0) != 0) return LinkStatus{LinkCode::kAddress, "'" + text + "': " + accepted};
  const std::string rest = text.substr(4);
  const std::size_t colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == rest.size()) {
    return LinkStatus{LinkCode::kAddress, "'" + text + "': " + accepted};
  }
  e.kind = Kind::kTcp;
  e.host = rest.substr(0, colon);
  if (e.host.size() > 2 && e.host.front() == '[' && e.host.back() == ']') e.host = e.host.substr(1, e.host.size() - 2);
  const std::string port = rest.substr(colon + 1);
  if (port.find_first_not_of("0123456789") != std::string::npos || port.size() > 5 || std::stoul(port) > 65535) {
    return LinkStatus{LinkCode::kAddress, "'" + text + "': port '" + port + "' is not 0..65535"};
  }
  e.port = static_cast<std::uint16_t>(std::stoul(port));
  return e;
}

std::string Endpoint::ToString() const {
  if (kind == Kind::kUnix) return "unix:" + path;
  const bool v6 = host.find(':') != std::string::npos;
  return "tcp:" + (v6 ? "[" + host + "]" : host) + ":" + std::to_string(port);
}

// -------------------------------------------------------------------------------------------- Connection

Connection::Connection(int fd, std::size_t max_message_bytes, std::string peer)
    : fd_(fd), peer_(std::move(peer)), decoder_(std::make_unique<FrameDecoder>(max_message_bytes)),
      max_send_bytes_(max_message_bytes) {
  SetNonBlocking(fd_);
  int one = 1;
  ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));  // harmless failure on Unix sockets
}

Connection::~Connection() { Close(); }

Connection::Connection(Connection&& other) noexcept
    : fd_(other.fd_), peer_(std::move(other.peer_)), decoder_(std::move(other.decoder_)),
      payload_(std::move(other.payload_)), max_send_bytes_(other.max_send_bytes_) {
  other.fd_ = -1;
}

Connection& Connection::operator=(Connection&& other) noexcept {
  if (this != &other) {
    Close();
    fd_ = other.fd_;
    peer_ = std::move(other.peer_);
    decoder_ = std::move(other.decoder_);
    payload_ = std::move(other.payload_);
    max_send_bytes_ = other.max_send_bytes_;
    other.fd_ = -1;
  }
  return *this;
}

void Connection::Close() {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
}

LinkResult<Connection> Connection::Connect(const Endpoint& endpoint, std::size_t max_message_bytes,
                                           std::chrono::milliseconds timeout) {
  sockaddr_storage address{};
  socklen_t length = 0;
  if (LinkStatus s = Address(endpoint, false, &address, &length); !s.ok()) return s;
  const int fd = ::socket(address.ss_family, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) return Errno("socket");
  const auto deadline = Clock::now() + timeout;
  if (::connect(fd, reinterpret_cast<sockaddr*>(&address), length) != 0) {
    if (errno != EINPROGRESS && errno != EAGAIN) {
      LinkStatus s = Errno("connect to " + endpoint.ToString());
      ::close(fd);
      return s;
    }
    if (LinkStatus s = WaitFor(fd, POLLOUT, deadline); !s.ok()) {
      ::close(fd);
      return LinkStatus{s.code(), "connect to " + endpoint.ToString() + ": " + s.message()};
    }
    int error = 0;
    socklen_t error_length = sizeof(error);
    ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &error, &error_length);
    if (error != 0) {
      ::close(fd);
      return LinkStatus{LinkCode::kIo, "connect to " + endpoint.ToString() + ": " + std::strerror(error)};
    }
  }
  return Connection(fd, max_message_bytes, endpoint.ToString());
}

LinkStatus Connection::Send(const google::protobuf::MessageLite& message, std::chrono::milliseconds timeout) {
  if (fd_ < 0) return {LinkCode::kClosed, "send on a closed connection"};
  std::string frame;
  if (LinkStatus s = EncodeFrame(message, max_send_bytes_, &frame); !s.ok()) return s;
  const auto deadline = Clock::now() + timeout;
  std::size_t sent = 0;
  while (sent < frame.size()) {
    const ssize_t n = ::send(fd_, frame.data() + sent, frame.size() - sent, MSG_NOSIGNAL);
    if (n > 0) {
      sent += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      if (LinkStatus s = WaitFor(fd_, POLLOUT, deadline); !s.ok()) {
        return {s.code(), "send to " + peer_ + ": " + s.message() + " (" + std::to_string(sent) + " of " +
                              std::to_string(frame.size()) + " bytes written)"};
      }
      continue;
    }
    if (n < 0 && (errno == EPIPE || errno == ECONNRESET)) return {LinkCode::kClosed, "peer " + peer_ + " closed"};
    return Errno("send to " + peer_);
  }
  return LinkStatus::Ok();
}

bool Connection::HasBufferedFrame() const { return decoder_ && decoder_->HasFrame(); }

LinkStatus Connection::Receive(google::protobuf::MessageLite* message, std::chrono::milliseconds timeout) {
  if (fd_ < 0) return {LinkCode::kClosed, "receive on a closed connection"};
  const auto deadline = Clock::now() + timeout;
  std::uint8_t chunk[65536];
  for (;;) {
    const FrameDecoder::Step step = decoder_->Next(&payload_);
    if (step == FrameDecoder::Step::kError) return decoder_->status();
    if (step == FrameDecoder::Step::kFrame) {
      if (!message->ParseFromString(payload_)) {
        return {LinkCode::kParse, "frame of " + std::to_string(payload_.size()) + " bytes from " + peer_ +
                                      " is not a valid " + message->GetTypeName()};
      }
      return LinkStatus::Ok();
    }
    const ssize_t n = ::recv(fd_, chunk, sizeof(chunk), 0);
    if (n > 0) {
      decoder_->Feed({chunk, static_cast<std::size_t>(n)});
      continue;
    }
    if (n == 0) {
      if (decoder_->buffered_bytes() > 0) {
        return {LinkCode::kTruncated, "stream from " + peer_ + " ended inside a frame (" +
                                          std::to_string(decoder_->buffered_bytes()) + " bytes pending)"};
      }
      return {LinkCode::kClosed, "peer " + peer_ + " closed the connection"};
    }
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) {
      if (LinkStatus s = WaitFor(fd_, POLLIN, deadline); !s.ok()) return s;
      continue;
    }
    if (errno == ECONNRESET) return {LinkCode::kClosed, "peer " + peer_ + " reset the connection"};
    return Errno("recv from " + peer_);
  }
}

// ---------------------------------------------------------------------------------------------- Listener

Listener::Listener(int fd, Endpoint endpoint, std::size_t max_message_bytes)
    : fd_(fd), endpoint_(std::move(endpoint)), max_message_bytes_(max_message_bytes) {}

Listener::~Listener() {
  if (fd_ >= 0) {
    ::close(fd_);
    if (endpoint_.kind == Endpoint::Kind::kUnix) ::unlink(endpoint_.path.c_str());
  }
}

Listener::Listener(Listener&& other) noexcept
    : fd_(other.fd_), endpoint_(std::move(other.endpoint_)), max_message_bytes_(other.max_message_bytes_) {
  other.fd_ = -1;
}

Listener& Listener::operator=(Listener&& other) noexcept {
  if (this != &other) {
    this->~Listener();
    fd_ = other.fd_;
    endpoint_ = std::move(other.endpoint_);
    max_message_bytes_ = other.max_message_bytes_;
    other.fd_ = -1;
  }
  return *this;
}

LinkResult<Listener> Listener::Listen(const Endpoint& endpoint, std::size_t max_message_bytes) {
  sockaddr_storage address{};
  socklen_t length = 0;
  if (LinkStatus s = Address(endpoint, true, &address, &length); !s.ok()) return s;
  const int fd = ::socket(address.ss_family, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) return Errno("socket");
  if (endpoint.kind == Endpoint::Kind::kTcp) {
    int one = 1;
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  } else {
    ::unlink(endpoint.path.c_str());  // a stale socket file from a previous run
  }
  if (::bind(fd, reinterpret_cast<sockaddr*>(&address), length) != 0 || ::listen(fd, 16) != 0) {
    LinkStatus s = Errno("listen on " + endpoint.ToString());
    ::close(fd);
    return s;
  }
  Endpoint bound = endpoint;
  if (endpoint.kind == Endpoint::Kind::kTcp) {
    sockaddr_storage actual{};
    socklen_t actual_length = sizeof(actual);
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&actual), &actual_length);
    bound.port = ntohs(actual.ss_family == AF_INET6 ? reinterpret_cast<sockaddr_in6*>(&actual)->sin6_port
                                                    : reinterpret_cast<sockaddr_in*>(&actual)->sin_port);
  }
  return Listener(fd, bound, max_message_bytes);
}

LinkResult<Connection> Listener::Accept(std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    sockaddr_storage peer{};
    socklen_t length = sizeof(peer);
    const int fd = ::accept4(fd_, reinterpret_cast<sockaddr*>(&peer), &length, SOCK_CLOEXEC | SOCK_NONBLOCK);
    if (fd >= 0) {
      std::string name = endpoint_.kind == Endpoint::Kind::kUnix ? "unix:" + endpoint_.path : "tcp peer";
      if (peer.ss_family == AF_INET) {
        char text[INET_ADDRSTRLEN] = {};
        const auto* in = reinterpret_cast<sockaddr_in*>(&peer);
        ::inet_ntop(AF_INET, &in->sin_addr, text, sizeof(text));
        name = "tcp:" + std::string(text) + ":" + std::to_string(ntohs(in->sin_port));
      }
      return Connection(fd, max_message_bytes_, name);
    }
    if (errno == EINTR || errno == ECONNABORTED) continue;
    if (errno != EAGAIN && errno != EWOULDBLOCK) return Errno("accept on " + endpoint_.ToString());
    if (LinkStatus s = WaitFor(fd_, POLLIN, deadline); !s.ok()) return s;
  }
}

}  // namespace ioct::proto
