#include "ioct/host/microscope_receiver.h"

#include <iostream>
#include <new>
#include <stdexcept>

#include "ioct/proto/frame_codec.h"
#include "ioct/proto/protocol_version.h"
#include "ioct/v1/bscan.pb.h"

namespace ioct::host {

using Clock = std::chrono::steady_clock;

void MicroscopeReceiverOptions::Validate() const {
  if (!proto::Endpoint::Parse(endpoint).ok()) {
    throw std::invalid_argument("MicroscopeReceiverOptions: endpoint '" + endpoint +
                                "'; expected tcp:HOST:PORT or unix:PATH");
  }
  if (hello_timeout.count() < 1)
    throw std::invalid_argument("MicroscopeReceiverOptions: hello_timeout < 1 ms");
  if (takeover_silence.count() < 1)
    throw std::invalid_argument("MicroscopeReceiverOptions: takeover_silence < 1 ms");
  assembler.Validate();
}

proto::LinkResult<std::unique_ptr<MicroscopeReceiver>> MicroscopeReceiver::Listen(
    const MicroscopeReceiverOptions& options) {
  options.Validate();
  proto::LinkResult<proto::Listener> listener =
      proto::Listener::Listen(proto::Endpoint::Parse(options.endpoint).value(), proto::kMaxBScanMessageBytes);
  if (!listener.ok()) return listener.status();
  return std::unique_ptr<MicroscopeReceiver>(new MicroscopeReceiver(std::move(listener.value()), options));
}

MicroscopeReceiver::MicroscopeReceiver(proto::Listener listener, const MicroscopeReceiverOptions& options)
    : listener_(std::move(listener)), options_(options), assembler_(options.assembler) {
  thread_ = std::thread([this] { Run(); });
}

MicroscopeReceiver::~MicroscopeReceiver() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  thread_.join();
}

std::string MicroscopeReceiver::endpoint() const { return listener_.endpoint().ToString(); }

std::uint64_t MicroscopeReceiver::connections() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return connections_;
}

std::uint64_t MicroscopeReceiver::volumes_assembled() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return volumes_;
}

std::uint64_t MicroscopeReceiver::bscans_rejected() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return rejected_;
}

std::string MicroscopeReceiver::last_problem() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return problem_;
}

void MicroscopeReceiver::Problem(const std::string& text) {
  std::lock_guard<std::mutex> lock(mutex_);
  problem_ = text;
}

bool MicroscopeReceiver::AcceptPending() {
  // A live stream is not interrupted: a second microscope waits in the listen backlog.
  if (connection_ && Clock::now() - last_message_ < options_.takeover_silence) return false;
  const auto wait = connection_ ? std::chrono::milliseconds(0) : std::chrono::milliseconds(50);
  proto::LinkResult<proto::Connection> accepted = listener_.Accept(wait);
  if (!accepted.ok()) return false;
  proto::Connection& connection = accepted.value();
  ioct::v1::MicroscopeToHost message;
  const proto::LinkStatus status = connection.Receive(&message, options_.hello_timeout);
  if (!status.ok() || !message.has_hello()) {
    Problem("microscope " + connection.peer() + ": no Hello first (" +
            (status.ok() ? std::string("got a B-scan") : status.ToString()) + "); connection closed");
    return false;
  }
  if (message.hello().role() != ioct::v1::ROLE_MICROSCOPE ||
      message.hello().protocol_version() != proto::kProtocolVersion) {
    Problem("peer " + connection.peer() + " '" + message.hello().name() +
            "' is not a microscope of protocol " + std::to_string(proto::kProtocolVersion) + " (role " +
            std::to_string(message.hello().role()) + ", version " +
            std::to_string(message.hello().protocol_version()) + "); connection closed");
    return false;
  }
  if (connection_) {
    Problem("microscope " + connection_->peer() + " silent for " +
            std::to_string(std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - last_message_).count()) +
            " ms: replaced by '" + message.hello().name() + "' (" + connection.peer() + ")");
  }
  connection_ = std::move(connection);
  last_message_ = Clock::now();
  assembler_.Restart();  // its volume ids start again; the buffers stay
  std::lock_guard<std::mutex> lock(mutex_);
  ++connections_;
  return true;
}

void MicroscopeReceiver::Publish(Clock::time_point now) {
  assembler_.Poll(now);
  if (!assembler_.TakeVolume(&taken_volume_, &taken_projection_, &taken_info_)) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    std::swap(taken_volume_, ready_volume_);
    std::swap(taken_projection_, ready_projection_);
    ready_info_ = taken_info_;
    have_ready_ = true;
    ++volumes_;
  }
  changed_.notify_all();
}

void MicroscopeReceiver::Run() {
  ioct::v1::MicroscopeToHost message;
  for (;;) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stop_) return;
    }
    (void)AcceptPending();
    if (!connection_) continue;
    const proto::LinkStatus status = connection_->Receive(&message, std::chrono::milliseconds(20));
    const Clock::time_point now = Clock::now();
    if (status.ok()) last_message_ = now;
    if (status.code() == proto::LinkCode::kTimeout) {
      Publish(now);
      continue;
    }
    if (!status.ok()) {
      if (status.code() != proto::LinkCode::kClosed) Problem("microscope link: " + status.ToString());
      connection_.reset();
      Publish(now + options_.assembler.volume_timeout);  // hand out what was being filled
      continue;
    }
    if (!message.has_bscan()) {
      Problem("microscope sent a second Hello; ignored");
      continue;
    }
    AssemblerStatus added;
    try {
      added = assembler_.Add(message.bscan(), now);
    } catch (const std::bad_alloc&) {
      // The volume fits max_volume_bytes but not this machine's memory now: drop this microscope and
      // its partial volume, keep serving (a new connection starts afresh).
      const ioct::v1::BScan& bscan = message.bscan();
      const std::string text = "microscope " + connection_->peer() + ": out of memory for volume " +
                               std::to_string(bscan.volume_id()) + " (" +
                               std::to_string(bscan.ascan_count()) + " x " +
                               std::to_string(bscan.bscan_count()) + " x " +
                               std::to_string(bscan.samples_per_ascan()) + " samples); connection closed";
      std::cerr << "ioct::host::MicroscopeReceiver: " << text << std::endl;
      Problem(text);
      connection_.reset();
      assembler_ = BScanAssembler(options_.assembler);
      continue;
    }
    if (!added.ok()) {
      std::lock_guard<std::mutex> lock(mutex_);
      ++rejected_;
      problem_ = std::string("B-scan ") + AssemblerCodeName(added.code) + ": " + added.message;
    }
    Publish(now);
  }
}

proto::LinkStatus MicroscopeReceiver::WaitForVolume(Clock::time_point not_before,
                                                    std::chrono::milliseconds timeout, Volume* volume,
                                                    AxialProjection* projection, AssembledVolumeInfo* info) {
  const std::int64_t not_before_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(not_before.time_since_epoch()).count();
  const Clock::time_point deadline = Clock::now() + timeout;
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    if (have_ready_ && ready_info_.first_acquisition_time_ns < not_before_ns) have_ready_ = false;  // too old
    if (have_ready_) break;
    if (changed_.wait_until(lock, deadline) == std::cv_status::timeout && !have_ready_) {
      return {proto::LinkCode::kTimeout,
              "no volume acquired after the requested time within " + std::to_string(timeout.count()) +
                  " ms" + (problem_.empty() ? std::string() : " (last problem: " + problem_ + ")")};
    }
  }
  std::swap(*volume, ready_volume_);
  std::swap(*projection, ready_projection_);
  *info = ready_info_;
  have_ready_ = false;
  return proto::LinkStatus::Ok();
}

}  // namespace ioct::host
