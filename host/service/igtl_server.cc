#include "ioct/host/service/igtl_server.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <deque>
#include <stdexcept>

#include "ioct/host/service/igtl_crc64.h"
#include "ioct/proto/connection.h"

namespace ioct::host::service::igtl {
namespace {

constexpr std::size_t kReadChunkBytes = 64 * 1024;
// Bytes written to one client per round, so that a fast reader of a 100 MB IMAGE does not starve the
// others (or the reading of commands) for the whole transfer.
constexpr std::size_t kWriteRoundBytes = 16u << 20;

std::string MiB(std::size_t bytes) { return std::to_string(bytes >> 20) + " MiB"; }

}  // namespace

struct IgtlServer::Client {
  Client(std::uint64_t client_id, ioct::proto::Connection&& accepted)
      : id(client_id), connection(std::move(accepted)) {}
  std::uint64_t id = 0;
  ioct::proto::Connection connection;  // owns the socket (its protobuf framing is not used)
  std::deque<std::shared_ptr<const OutgoingMessage>> queue;
  std::size_t queued_bytes = 0;
  std::size_t front_sent = 0;  // bytes of queue.front() already written
  std::uint64_t bytes_sent = 0;
  std::chrono::steady_clock::time_point last_progress = std::chrono::steady_clock::now();  // or queue empty
  std::vector<std::uint8_t> in;
  bool has_header = false;
  Header header;
};

struct IgtlServer::Sockets {
  ioct::proto::Listener listener;
  std::vector<std::unique_ptr<Client>> clients;
  int wake_read = -1;
  int wake_write = -1;
  std::uint64_t next_client_id = 1;
  ~Sockets() {
    if (wake_read >= 0) ::close(wake_read);
    if (wake_write >= 0) ::close(wake_write);
  }
  void Wake() const {
    const char byte = 1;
    (void)!::write(wake_write, &byte, 1);  // a full pipe already wakes the thread
  }
};

void IgtlServerOptions::Validate() const {
  auto check = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("IgtlServerOptions: " + what);
  };
  const auto parsed = ioct::proto::Endpoint::Parse(endpoint);
  check(parsed.ok() && parsed.value().kind == ioct::proto::Endpoint::Kind::kTcp,
        "endpoint '" + endpoint + "'; accepted: \"tcp:HOST:PORT\"");
  check(max_clients >= 1 && max_clients <= 64,
        "max_clients = " + std::to_string(max_clients) + "; accepted: [1, 64]");
  check(max_queued_bytes >= (1u << 20) && max_queued_bytes <= (std::size_t{16} << 30),
        "max_queued_bytes = " + std::to_string(max_queued_bytes) + "; accepted: [1 MiB, 16 GiB]");
  check(stall_timeout.count() >= 100 && stall_timeout.count() <= 60000,
        "stall_timeout = " + std::to_string(stall_timeout.count()) + " ms; accepted: [100, 60000]");
  check(max_receive_body_bytes >= 1024 && max_receive_body_bytes <= (64u << 20),
        "max_receive_body_bytes = " + std::to_string(max_receive_body_bytes) + "; accepted: [1 KiB, 64 MiB]");
}

IgtlServer::IgtlServer(const IgtlServerOptions& options, std::function<void(const std::string&)> log,
                       std::function<void()> on_receive)
    : options_(options), log_(std::move(log)), on_receive_(std::move(on_receive)) {
  options_.Validate();
  auto listener = ioct::proto::Listener::Listen(ioct::proto::Endpoint::Parse(options_.endpoint).value(), 0);
  if (!listener.ok())
    throw std::runtime_error("OpenIGTLink endpoint " + options_.endpoint +
                             ": cannot listen: " + listener.status().ToString());
  endpoint_ = listener.value().endpoint().ToString();
  int fds[2];
  if (::pipe2(fds, O_NONBLOCK | O_CLOEXEC) != 0)
    throw std::runtime_error(std::string("OpenIGTLink server: pipe2: ") + std::strerror(errno));
  sockets_.reset(new Sockets{std::move(listener.value()), {}, fds[0], fds[1], 1});
  thread_ = std::thread([this] { Run(); });
}

IgtlServer::~IgtlServer() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  sockets_->Wake();
  if (thread_.joinable()) thread_.join();
}

void IgtlServer::Log(const std::string& line) const {
  if (log_) log_(line);
}

void IgtlServer::Publish(std::shared_ptr<const OutgoingMessage> message) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    auto same = std::find_if(latest_.begin(), latest_.end(), [&](const auto& kept) {
      return kept->type == message->type && kept->device_name == message->device_name;
    });
    if (same != latest_.end()) {
      *same = message;
    } else {
      latest_.push_back(message);
    }
    pending_.emplace_back(0, std::move(message));
  }
  sockets_->Wake();
}

bool IgtlServer::Drain(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mutex_);
  return drained_.wait_for(lock, timeout,
                           [this] { return stopping_ || (queues_empty_ && pending_.empty()); });
}

void IgtlServer::SendTo(std::uint64_t client_id, std::shared_ptr<const OutgoingMessage> message) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    pending_.emplace_back(client_id, std::move(message));
  }
  sockets_->Wake();
}

void IgtlServer::TakeReceived(std::vector<Received>* received) {
  const std::lock_guard<std::mutex> lock(mutex_);
  for (Received& message : received_) received->push_back(std::move(message));
  received_.clear();
}

int IgtlServer::client_count() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return client_count_;
}

std::uint64_t IgtlServer::images_coalesced() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return images_coalesced_;
}

std::uint64_t IgtlServer::clients_dropped() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return clients_dropped_;
}

bool IgtlServer::Enqueue(Client* client, std::shared_ptr<const OutgoingMessage> message, std::string* why) {
  if (message->type == "IMAGE") {
    // A newer IMAGE of the same device replaces one not yet started, and goes to the end of the queue, after
    // the older volume's pose: a client reading slower than volumes come gets the newest, not a backlog.
    for (std::size_t n = client->front_sent > 0 ? 1 : 0; n < client->queue.size(); ++n) {
      const OutgoingMessage& queued = *client->queue[n];
      if (queued.type != "IMAGE" || queued.device_name != message->device_name) continue;
      client->queued_bytes -= queued.size();
      client->queue.erase(client->queue.begin() + static_cast<std::ptrdiff_t>(n));
      const std::lock_guard<std::mutex> lock(mutex_);
      ++images_coalesced_;
      break;
    }
  }
  if (client->queue.empty()) client->last_progress = std::chrono::steady_clock::now();
  if (client->queued_bytes + message->size() > options_.max_queued_bytes) {
    *why = "not reading fast enough: " + std::to_string(client->queue.size()) + " messages (" +
           MiB(client->queued_bytes) + ") unsent after " + MiB(client->bytes_sent) + " sent, and " +
           message->type + " " + message->device_name + " would pass the bound of " +
           MiB(options_.max_queued_bytes) + " (igtl.send_queue_mib)";
    return false;
  }
  client->queued_bytes += message->size();
  client->queue.push_back(std::move(message));
  return true;
}

void IgtlServer::Accept(std::vector<std::unique_ptr<Client>>* accepted) {
  for (;;) {
    auto connection = sockets_->listener.Accept(std::chrono::milliseconds(0));
    if (!connection.ok()) return;  // none pending
    const std::string peer = connection.value().peer();
    if (static_cast<int>(sockets_->clients.size() + accepted->size()) >= options_.max_clients) {
      Log("igtl: refused " + peer + ": already " + std::to_string(options_.max_clients) +
          " clients (igtl.max_clients)");
      continue;  // closed as `connection` goes
    }
    auto client = std::make_unique<Client>(sockets_->next_client_id++, std::move(connection.value()));
    Log("igtl: client " + std::to_string(client->id) + " connected from " + peer);
    accepted->push_back(std::move(client));
  }
}

bool IgtlServer::Read(Client* client, std::string* why, bool* fault) {
  std::uint8_t chunk[kReadChunkBytes];
  for (int round = 0; round < 16; ++round) {
    const ssize_t got = ::recv(client->connection.fd(), chunk, sizeof(chunk), 0);
    if (got == 0) {
      *fault = client->has_header || !client->in.empty();
      *why = *fault ? "closed the connection inside a message" : "closed the connection";
      return false;
    }
    if (got < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return true;
      *fault = true;
      *why = std::string("receive failed: ") + std::strerror(errno);
      return false;
    }
    client->in.insert(client->in.end(), chunk, chunk + got);
    for (;;) {
      if (!client->has_header) {
        if (client->in.size() < kHeaderBytes) break;
        client->header =
            UnpackHeader(std::span<const std::uint8_t, kHeaderBytes>(client->in.data(), kHeaderBytes));
        client->in.erase(client->in.begin(), client->in.begin() + kHeaderBytes);
        client->has_header = true;
        const Header& h = client->header;
        *fault = true;
        if (h.version != 1 && h.version != 2) {
          *why = "header version " + std::to_string(h.version) + " (" + h.type + "); accepted: 1 or 2";
          return false;
        }
        if (h.body_bytes > options_.max_receive_body_bytes) {
          *why = "oversize body: " + h.type + " " + h.device_name + " of " + std::to_string(h.body_bytes) +
                 " bytes; accepted: at most " + std::to_string(options_.max_receive_body_bytes);
          return false;
        }
      }
      if (client->in.size() < client->header.body_bytes) break;
      const Header header = client->header;
      const std::span<const std::uint8_t> body(client->in.data(), header.body_bytes);
      *fault = true;
      if (const std::uint64_t crc = Crc64(body); crc != header.crc) {
        char text[96];
        std::snprintf(text, sizeof(text), "bad CRC: %s %s: header 0x%016llx, body 0x%016llx",
                      header.type.c_str(), header.device_name.c_str(),
                      static_cast<unsigned long long>(header.crc), static_cast<unsigned long long>(crc));
        *why = text;
        return false;
      }
      std::span<const std::uint8_t> content;
      if (!MessageContent(header, body, &content, why)) return false;
      Received message{client->id, client->connection.peer(), header, {content.begin(), content.end()}};
      client->in.erase(client->in.begin(),
                       client->in.begin() + static_cast<std::ptrdiff_t>(header.body_bytes));
      client->has_header = false;
      {
        const std::lock_guard<std::mutex> lock(mutex_);
        received_.push_back(std::move(message));
      }
      if (on_receive_) on_receive_();
    }
  }
  return true;
}

bool IgtlServer::Write(Client* client, std::string* why) {
  std::size_t written = 0;
  while (!client->queue.empty() && written < kWriteRoundBytes) {
    const OutgoingMessage& message = *client->queue.front();
    iovec parts[2];
    int count = 0;
    std::size_t at = client->front_sent;
    if (at < message.head.size()) {
      parts[count++] = {const_cast<std::uint8_t*>(message.head.data() + at), message.head.size() - at};
      at = 0;
    } else {
      at -= message.head.size();
    }
    if (at < message.tail.size())
      parts[count++] = {const_cast<std::uint8_t*>(message.tail.data() + at),
                        std::min(message.tail.size() - at, kWriteRoundBytes)};
    msghdr header{};
    header.msg_iov = parts;
    header.msg_iovlen = static_cast<std::size_t>(count);
    const ssize_t sent = ::sendmsg(client->connection.fd(), &header, MSG_NOSIGNAL);  // no SIGPIPE
    if (sent < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return true;
      *why = std::string("send failed: ") + std::strerror(errno);
      return false;
    }
    written += static_cast<std::size_t>(sent);
    if (sent > 0) client->last_progress = std::chrono::steady_clock::now();
    client->bytes_sent += static_cast<std::uint64_t>(sent);
    client->front_sent += static_cast<std::size_t>(sent);
    if (client->front_sent == message.size()) {
      client->queued_bytes -= message.size();
      client->front_sent = 0;
      client->queue.pop_front();
    }
  }
  return true;
}

void IgtlServer::Run() {
  auto& clients = sockets_->clients;
  std::vector<pollfd> fds;
  auto drop = [&](std::size_t n, const std::string& why, bool fault) {
    Log("igtl: client " + std::to_string(clients[n]->id) + " (" + clients[n]->connection.peer() + ") " +
        (fault ? "dropped: " : "left: ") + why);
    clients.erase(clients.begin() + static_cast<std::ptrdiff_t>(n));
    const std::lock_guard<std::mutex> lock(mutex_);
    client_count_ = static_cast<int>(clients.size());
    if (fault) ++clients_dropped_;
  };
  for (;;) {
    fds.clear();
    fds.push_back({sockets_->wake_read, POLLIN, 0});
    fds.push_back({sockets_->listener.fd(), POLLIN, 0});
    for (const auto& client : clients)
      fds.push_back(
          {client->connection.fd(), static_cast<short>(POLLIN | (client->queue.empty() ? 0 : POLLOUT)), 0});
    if (::poll(fds.data(), fds.size(), 200) < 0 && errno != EINTR)
      Log(std::string("igtl: poll failed: ") + std::strerror(errno));
    char drain[256];
    while (::read(sockets_->wake_read, drain, sizeof(drain)) > 0) {
    }
    // Read (fds[2 + n] is clients[n] as polled; drops happen after this pass).
    std::vector<std::pair<std::uint64_t, std::pair<std::string, bool>>> gone;
    for (std::size_t n = 0; n < clients.size(); ++n) {
      if ((fds[2 + n].revents & (POLLIN | POLLHUP | POLLERR)) == 0) continue;
      std::string why;
      bool fault = false;
      if (!Read(clients[n].get(), &why, &fault)) gone.push_back({clients[n]->id, {why, fault}});
    }
    for (const auto& [id, reason] : gone) {
      for (std::size_t n = 0; n < clients.size(); ++n)
        if (clients[n]->id == id) {
          drop(n, reason.first, reason.second);
          break;
        }
    }
    std::vector<std::unique_ptr<Client>> accepted;
    if (fds[1].revents != 0) Accept(&accepted);
    std::vector<std::pair<std::uint64_t, std::shared_ptr<const OutgoingMessage>>> pending;
    std::vector<std::shared_ptr<const OutgoingMessage>> latest;
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      if (stopping_) break;
      pending.swap(pending_);
      if (!accepted.empty()) latest = latest_;  // taken with the same lock: no message missed or doubled
      if (!pending.empty() || !accepted.empty()) queues_empty_ = false;
    }
    for (auto& client : accepted) {
      for (const auto& message : latest) {
        std::string why;
        (void)Enqueue(client.get(), message, &why);  // the latest of each kind fits unless the bound is tiny
      }
    }
    std::vector<std::pair<std::size_t, std::string>> slow;
    for (std::size_t n = 0; n < clients.size(); ++n) {
      std::string why;
      for (const auto& [to, message] : pending) {
        if ((to == 0 || to == clients[n]->id) && !Enqueue(clients[n].get(), message, &why)) {
          slow.emplace_back(n, why);
          break;
        }
      }
    }
    for (auto it = slow.rbegin(); it != slow.rend(); ++it) drop(it->first, it->second, true);
    for (auto& client : accepted) clients.push_back(std::move(client));
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      client_count_ = static_cast<int>(clients.size());
    }
    for (std::size_t n = 0; n < clients.size();) {
      std::string why;
      if (!Write(clients[n].get(), &why)) {
        drop(n, why, true);
        continue;
      }
      Client& client = *clients[n];
      if (!client.queue.empty() &&
          std::chrono::steady_clock::now() - client.last_progress > options_.stall_timeout) {
        drop(n,
             "stalled: took no byte for " + std::to_string(options_.stall_timeout.count()) + " ms with " +
                 std::to_string(client.queue.size()) + " messages (" + MiB(client.queued_bytes) + ") waiting",
             true);
        continue;
      }
      ++n;
    }
    const bool all_sent =
        std::all_of(clients.begin(), clients.end(), [](const auto& client) { return client->queue.empty(); });
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      queues_empty_ = all_sent && pending_.empty();
    }
    if (all_sent) drained_.notify_all();
  }
  const std::lock_guard<std::mutex> lock(mutex_);
  client_count_ = 0;
  clients.clear();
}

}  // namespace ioct::host::service::igtl
