#include "ioct/host/service/operator_server.h"

#include <fcntl.h>
#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "ioct/proto/connection.h"
#include "ioct/proto/frame_codec.h"
#include "ioct/proto/motion_validation.h"
#include "ioct/proto/protocol_version.h"

namespace ioct::host::service {

using Clock = std::chrono::steady_clock;

struct OperatorServer::Client {
  std::uint64_t id = 0;
  ioct::proto::Connection connection;
  bool hello_done = false;
  Clock::time_point connected;
  std::uint64_t sent_state_version = 0;
  std::deque<ioct::v1::HostToOperator> replies;
};

struct OperatorServer::Listening {
  ioct::proto::Listener listener;
  std::vector<std::unique_ptr<Client>> clients;
  int wake_read = -1;
  int wake_write = -1;
  std::uint64_t next_client_id = 1;
  ~Listening() {
    if (wake_read >= 0) ::close(wake_read);
    if (wake_write >= 0) ::close(wake_write);
  }
};

void OperatorServerOptions::Validate() const {
  auto check = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("OperatorServerOptions: " + what);
  };
  check(!endpoint.empty(), "endpoint is empty; expected \"tcp:HOST:PORT\" or \"unix:PATH\"");
  check(max_clients >= 1 && max_clients <= 64,
        "max_clients = " + std::to_string(max_clients) + "; expected [1, 64]");
  check(hello_timeout.count() >= 1 && hello_timeout.count() <= 60000,
        "hello_timeout = " + std::to_string(hello_timeout.count()) + " ms; expected [1, 60000]");
  check(send_timeout.count() >= 1 && send_timeout.count() <= 60000,
        "send_timeout = " + std::to_string(send_timeout.count()) + " ms; expected [1, 60000]");
  check(max_queued_replies >= 1 && max_queued_replies <= 4096,
        "max_queued_replies = " + std::to_string(max_queued_replies) + "; expected [1, 4096]");
}

OperatorServer::OperatorServer(const OperatorServerOptions& options,
                               std::function<void(const std::string&)> log)
    : options_(options), log_(std::move(log)) {
  options_.Validate();
  const auto endpoint = ioct::proto::Endpoint::Parse(options_.endpoint);
  if (!endpoint.ok())
    throw std::invalid_argument("OperatorServerOptions: endpoint " + options_.endpoint + ": " +
                                endpoint.status().message());
  // Accepted connections receive commands (64 KiB at most) and send states and images (16 MiB at most).
  auto listener = ioct::proto::Listener::Listen(endpoint.value(), ioct::proto::kMaxOperatorCommandBytes);
  if (!listener.ok())
    throw std::runtime_error("operator endpoint " + options_.endpoint +
                             ": cannot listen: " + listener.status().ToString());
  endpoint_ = listener.value().endpoint().ToString();
  int fds[2];
  if (::pipe2(fds, O_NONBLOCK | O_CLOEXEC) != 0)
    throw std::runtime_error(std::string("operator server: pipe2: ") + std::strerror(errno));
  listening_.reset(new Listening{std::move(listener.value()), {}, fds[0], fds[1], 1});
  thread_ = std::thread([this] { Run(); });
}

OperatorServer::~OperatorServer() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  Wake();
  if (thread_.joinable()) thread_.join();
}

void OperatorServer::Log(const std::string& line) const {
  if (log_) log_(line);
}

void OperatorServer::PublishState(const ioct::v1::ServiceState& state) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    *latest_state_.mutable_state() = state;
    has_state_ = true;
    ++state_version_;
  }
  const char byte = 1;
  (void)!::write(listening_->wake_write, &byte, 1);  // a full pipe already wakes the thread
}

void OperatorServer::Reply(std::uint64_t client_id, const ioct::v1::CommandReply& reply) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    ioct::v1::HostToOperator message;
    *message.mutable_reply() = reply;
    outgoing_replies_.emplace_back(client_id, std::move(message));
  }
  const char byte = 1;
  (void)!::write(listening_->wake_write, &byte, 1);
}

bool OperatorServer::WaitForCommands(std::chrono::milliseconds timeout,
                                     std::vector<ReceivedCommand>* commands) {
  std::unique_lock<std::mutex> lock(mutex_);
  commands_ready_.wait_for(lock, timeout, [this] { return !commands_.empty() || woken_ || stopping_; });
  woken_ = false;
  if (commands_.empty()) return false;
  while (!commands_.empty()) {
    commands->push_back(std::move(commands_.front()));
    commands_.pop_front();
  }
  return true;
}

void OperatorServer::Wake() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    woken_ = true;
  }
  commands_ready_.notify_all();
  const char byte = 1;
  (void)!::write(listening_->wake_write, &byte, 1);
}

int OperatorServer::client_count() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return client_count_;
}

bool OperatorServer::client_connected(std::uint64_t client_id) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return connected_ids_.count(client_id) > 0;
}

std::uint64_t OperatorServer::clients_dropped() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return clients_dropped_;
}

void OperatorServer::AcceptPending() {
  for (;;) {
    auto accepted = listening_->listener.Accept(std::chrono::milliseconds(0));
    if (!accepted.ok()) return;  // kTimeout: none pending (other errors: tried again next round)
    ioct::proto::Connection connection = std::move(accepted.value());
    connection.set_max_send_bytes(ioct::proto::kMaxOperatorStreamBytes);
    const std::string peer = connection.peer();
    if (static_cast<int>(listening_->clients.size()) >= options_.max_clients) {
      Log("operator: refused " + peer + ": already " + std::to_string(options_.max_clients) +
          " clients (operator.max_clients)");
      continue;  // closed when `connection` goes out of scope
    }
    ioct::v1::HostToOperator hello;
    hello.mutable_hello()->set_protocol_version(ioct::proto::kProtocolVersion);
    hello.mutable_hello()->set_role(ioct::v1::ROLE_HOST);
    hello.mutable_hello()->set_name(options_.name);
    if (auto sent = connection.Send(hello, options_.send_timeout); !sent.ok()) {
      Log("operator: dropped " + peer + ": cannot send Hello: " + sent.ToString());
      continue;
    }
    auto client = std::make_unique<Client>(
        Client{listening_->next_client_id++, std::move(connection), false, Clock::now(), 0, {}});
    Log("operator: client " + std::to_string(client->id) + " connected from " + peer);
    const std::uint64_t id = client->id;
    listening_->clients.push_back(std::move(client));
    const std::lock_guard<std::mutex> lock(mutex_);
    ++client_count_;
    connected_ids_.insert(id);
  }
}

bool OperatorServer::ReadFrom(Client* client, std::string* why, bool* orderly) {
  // A bounded number of messages per round, so that one flooding client cannot starve the others.
  for (int n = 0; n < 64; ++n) {
    ioct::v1::OperatorToHost message;
    const ioct::proto::LinkStatus status = client->connection.Receive(&message, std::chrono::milliseconds(0));
    if (status.code() == ioct::proto::LinkCode::kTimeout) return true;
    if (!status.ok()) {
      *why = status.ToString();
      *orderly = status.code() == ioct::proto::LinkCode::kClosed;
      return false;
    }
    if (!client->hello_done) {
      if (!message.has_hello()) {
        *why = "sent something other than Hello first";
        return false;
      }
      if (auto valid = ioct::proto::ValidateHello(message.hello(), ioct::v1::ROLE_OPERATOR); !valid.ok()) {
        *why = "bad Hello: " + valid.ToString();
        return false;
      }
      client->hello_done = true;
      Log("operator: client " + std::to_string(client->id) + " is \"" + message.hello().name() + "\"");
      continue;
    }
    if (!message.has_command()) {
      *why = message.has_hello() ? "sent Hello twice" : "sent a message with neither Hello nor command";
      return false;
    }
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      commands_.push_back({client->id, client->connection.peer(), std::move(*message.mutable_command())});
    }
    commands_ready_.notify_all();
  }
  return true;
}

bool OperatorServer::WriteTo(Client* client, std::string* why) {
  if (!client->hello_done) return true;
  ioct::v1::HostToOperator state;
  bool send_state = false;
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (has_state_ && client->sent_state_version != state_version_) {
      state = latest_state_;
      client->sent_state_version = state_version_;
      send_state = true;
    }
  }
  if (send_state) {
    if (auto sent = client->connection.Send(state, options_.send_timeout); !sent.ok()) {
      *why = "not reading its state: " + sent.ToString();
      return false;
    }
  }
  while (!client->replies.empty()) {
    if (auto sent = client->connection.Send(client->replies.front(), options_.send_timeout); !sent.ok()) {
      *why = "not reading its replies: " + sent.ToString();
      return false;
    }
    client->replies.pop_front();
  }
  return true;
}

void OperatorServer::Drop(std::size_t n, const std::string& why, bool counted) {
  auto& clients = listening_->clients;
  Log("operator: client " + std::to_string(clients[n]->id) + " (" + clients[n]->connection.peer() + ") " +
      (counted ? "dropped: " : "left: ") + why);
  const std::uint64_t id = clients[n]->id;
  clients.erase(clients.begin() + static_cast<std::ptrdiff_t>(n));
  const std::lock_guard<std::mutex> lock(mutex_);
  --client_count_;
  connected_ids_.erase(id);
  if (counted) ++clients_dropped_;
}

void OperatorServer::Run() {
  auto& clients = listening_->clients;
  std::vector<pollfd> fds;
  for (;;) {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      if (stopping_) break;
    }
    fds.clear();
    fds.push_back({listening_->wake_read, POLLIN, 0});
    fds.push_back({listening_->listener.fd(), POLLIN, 0});
    for (const auto& client : clients) fds.push_back({client->connection.fd(), POLLIN, 0});
    // 100 ms bounds how late a missed Hello deadline is noticed.
    if (::poll(fds.data(), fds.size(), 100) < 0 && errno != EINTR) {
      Log(std::string("operator: poll failed: ") + std::strerror(errno));
    }
    char drain[256];
    while (::read(listening_->wake_read, drain, sizeof(drain)) > 0) {
    }
    // Readable clients first (fds[2 + n] matches clients[n] as they were before any accept or drop).
    std::vector<std::uint64_t> readable;
    for (std::size_t n = 0; n < clients.size(); ++n) {
      if (fds[2 + n].revents != 0 || clients[n]->connection.HasBufferedFrame())
        readable.push_back(clients[n]->id);
    }
    for (std::size_t n = 0; n < clients.size();) {
      const bool is_readable = std::find(readable.begin(), readable.end(), clients[n]->id) != readable.end();
      std::string why;
      bool orderly = false;
      if (is_readable && !ReadFrom(clients[n].get(), &why, &orderly)) {
        Drop(n, why, !orderly);
        continue;
      }
      if (!clients[n]->hello_done && Clock::now() - clients[n]->connected > options_.hello_timeout) {
        Drop(n, "no Hello within " + std::to_string(options_.hello_timeout.count()) + " ms", true);
        continue;
      }
      ++n;
    }
    if (fds[1].revents != 0) AcceptPending();
    // Hand the replies to their clients, then write.
    std::vector<std::pair<std::uint64_t, ioct::v1::HostToOperator>> replies;
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      replies.swap(outgoing_replies_);
    }
    for (auto& [id, reply] : replies) {
      for (auto& client : clients) {
        if (client->id == id) client->replies.push_back(std::move(reply));
      }
    }
    for (std::size_t n = 0; n < clients.size();) {
      std::string why;
      if (clients[n]->replies.size() > options_.max_queued_replies) {
        Drop(n, "more than " + std::to_string(options_.max_queued_replies) + " replies waiting", true);
        continue;
      }
      if (!WriteTo(clients[n].get(), &why)) {
        Drop(n, why, true);
        continue;
      }
      ++n;
    }
  }
  const std::lock_guard<std::mutex> lock(mutex_);
  client_count_ = 0;
  connected_ids_.clear();
  clients.clear();
}

ioct::v1::CommandReply MakeReply(std::uint64_t id, ioct::v1::CommandOutcome outcome,
                                 const std::string& message) {
  ioct::v1::CommandReply reply;
  reply.set_command_id(id);
  reply.set_ok(outcome == ioct::v1::COMMAND_OUTCOME_DONE);
  reply.set_outcome(outcome);
  reply.set_message(message);
  return reply;
}

std::string CommandName(const ioct::v1::OperatorCommand& command) {
  using Body = ioct::v1::OperatorCommand::BodyCase;
  switch (command.body_case()) {
    case Body::kSelectTarget:
      return "select_target";
    case Body::kApprovePlan:
      return "approve_plan " + std::to_string(command.approve_plan().plan_id());
    case Body::kRejectPlan:
      return "reject_plan " + std::to_string(command.reject_plan().plan_id());
    case Body::kAbort:
      return "abort";
    case Body::kCalibrate:
      return "calibrate";
    case Body::kRetract:
      return "retract";
    case Body::kImage:
      return "image";
    case Body::kStartNavigation:
      return "start_navigation";
    default:
      return "empty";
  }
}

}  // namespace ioct::host::service
