#pragma once
// A raw OpenIGTLink client over a blocking TCP socket, for the bridge's tests: sends bytes as given and
// reads whole messages (header, then body) with our own decoder. Test code only.

#include <doctest/doctest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <optional>
#include <string>
#include <vector>

#include "ioct/host/service/igtl_crc64.h"
#include "ioct/host/service/igtl_messages.h"
#include "ioct/proto/connection.h"

namespace ioct::host::service::igtl::testing {

struct Message {
  Header header;
  std::vector<std::uint8_t> body;
};

class TestClient {
 public:
  explicit TestClient(const std::string& endpoint) {
    auto parsed = ioct::proto::Endpoint::Parse(endpoint);
    REQUIRE(parsed.ok());
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    REQUIRE(fd_ >= 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(parsed.value().port);
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(::connect(fd_, reinterpret_cast<sockaddr*>(&address), sizeof(address)) == 0);
  }
  ~TestClient() {
    if (fd_ >= 0) ::close(fd_);
  }
  TestClient(const TestClient&) = delete;
  TestClient& operator=(const TestClient&) = delete;

  void Send(const std::vector<std::uint8_t>& bytes) const {
    REQUIRE(::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(bytes.size()));
  }
  void Send(const OutgoingMessage& message) const {
    std::vector<std::uint8_t> bytes(message.head);
    bytes.insert(bytes.end(), message.tail.begin(), message.tail.end());
    Send(bytes);
  }

  // The next whole message within `timeout`; nothing on timeout or when the server closed.
  std::optional<Message> Receive(std::chrono::milliseconds timeout = std::chrono::milliseconds(3000)) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      if (buffer_.size() >= kHeaderBytes) {
        Message message;
        message.header =
            UnpackHeader(std::span<const std::uint8_t, kHeaderBytes>(buffer_.data(), kHeaderBytes));
        if (buffer_.size() >= kHeaderBytes + message.header.body_bytes) {
          message.body.assign(
              buffer_.begin() + kHeaderBytes,
              buffer_.begin() + static_cast<std::ptrdiff_t>(kHeaderBytes + message.header.body_bytes));
          buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(
                                                               kHeaderBytes + message.header.body_bytes));
          CHECK(Crc64(message.body) == message.header.crc);
          return message;
        }
      }
      if (!Fill(deadline)) return std::nullopt;
    }
  }

  // The next message of `type` from `device` within `timeout`; the others that come first are kept for
  // later calls, in order.
  std::optional<Message> ReceiveFrom(const std::string& type, const std::string& device,
                                     std::chrono::milliseconds timeout = std::chrono::milliseconds(3000)) {
    auto matches = [&](const Message& m) { return m.header.type == type && m.header.device_name == device; };
    for (auto it = kept_.begin(); it != kept_.end(); ++it) {
      if (!matches(*it)) continue;
      Message message = std::move(*it);
      kept_.erase(it);
      return message;
    }
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      auto message = Receive(
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()));
      if (!message) return std::nullopt;
      if (matches(*message)) return message;
      kept_.push_back(std::move(*message));
    }
    return std::nullopt;
  }

  // True when the server closes the connection within `timeout` (messages before that are skipped).
  bool ClosedWithin(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (Fill(deadline)) buffer_.clear();
    return closed_;
  }

 private:
  bool Fill(std::chrono::steady_clock::time_point deadline) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0 || closed_) return false;
    pollfd fd{fd_, POLLIN, 0};
    if (::poll(&fd, 1, static_cast<int>(left.count())) <= 0) return false;
    std::uint8_t chunk[1 << 16];
    const ssize_t got = ::recv(fd_, chunk, sizeof(chunk), 0);
    if (got <= 0) {
      closed_ = true;
      return false;
    }
    buffer_.insert(buffer_.end(), chunk, chunk + got);
    return true;
  }

  int fd_ = -1;
  bool closed_ = false;
  std::vector<std::uint8_t> buffer_;
  std::vector<Message> kept_;
};

}  // namespace ioct::host::service::igtl::testing
