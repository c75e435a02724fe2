#include "ioct/host/service/igtl_bridge.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "ioct/host/needle_pose.h"
#include "ioct/host/service/igtl_volume_image.h"

namespace ioct::host::service::igtl {
namespace {

constexpr const char* kVolumeDevice = "Volume";
constexpr const char* kTargetDevice = "Target";
constexpr const char* kCommandDevice = "Command";
constexpr std::size_t kKeptVolumeTimes = 64;

std::int64_t UnixNsNow() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::shared_ptr<const OutgoingMessage> StatusMessage(const std::string& device, std::uint64_t timestamp,
                                                     const Status& status) {
  return MakeMessage("STATUS", device, timestamp, PackStatus(status));
}

std::shared_ptr<const OutgoingMessage> StringMessage(const std::string& device, std::uint64_t timestamp,
                                                     std::string text) {
  if (text.size() > 65535) text.resize(65535);
  return MakeMessage("STRING", device, timestamp, PackString(text));
}

// "approve_plan 12 why" -> ("approve_plan", "12 why").
std::pair<std::string, std::string> SplitWord(const std::string& text) {
  const std::size_t begin = text.find_first_not_of(" \t\r\n");
  if (begin == std::string::npos) return {"", ""};
  const std::size_t end = text.find_first_of(" \t\r\n", begin);
  if (end == std::string::npos) return {text.substr(begin), ""};
  const std::size_t rest = text.find_first_not_of(" \t\r\n", end);
  std::string tail = rest == std::string::npos ? "" : text.substr(rest);
  while (!tail.empty() && (tail.back() == '\n' || tail.back() == '\r' || tail.back() == ' ')) tail.pop_back();
  return {text.substr(begin, end - begin), tail};
}

// A plan id: a positive decimal number.
bool ParsePlanId(const std::string& text, std::uint64_t* id) {
  if (text.empty() || text.size() > 19 || text.find_first_not_of("0123456789") != std::string::npos)
    return false;
  *id = std::stoull(text);
  return *id > 0;
}

std::uint16_t StatusCodeOf(ioct::v1::CommandOutcome outcome) {
  switch (outcome) {
    case ioct::v1::COMMAND_OUTCOME_DONE:
      return static_cast<std::uint16_t>(StatusCode::kOk);
    case ioct::v1::COMMAND_OUTCOME_REFUSED:
      return static_cast<std::uint16_t>(StatusCode::kNotReady);
    case ioct::v1::COMMAND_OUTCOME_UNAVAILABLE:
      return static_cast<std::uint16_t>(StatusCode::kNotFound);
    default:
      return static_cast<std::uint16_t>(StatusCode::kConfigurationError);
  }
}

}  // namespace

void IgtlBridgeOptions::Validate() const {
  server.Validate();
  if (image_downsample < 1 || image_downsample > 16)
    throw std::invalid_argument("IgtlBridgeOptions: image_downsample = " + std::to_string(image_downsample) +
                                "; accepted: an integer in [1, 16]");
  for (const std::string& command : string_commands) {
    if (std::find_if(std::begin(kStringCommands), std::end(kStringCommands),
                     [&](const char* known) { return command == known; }) == std::end(kStringCommands))
      throw std::invalid_argument("IgtlBridgeOptions: string command '" + command +
                                  "'; accepted: \"abort\", \"reject_plan\", \"approve_plan\"");
  }
}

IgtlBridge::IgtlBridge(const IgtlBridgeOptions& options, std::function<void(const std::string&)> log,
                       std::function<void()> wake)
    : options_(options), log_(std::move(log)) {
  options_.Validate();
  server_ = std::make_unique<IgtlServer>(options_.server, log_, std::move(wake));
  thread_ = std::thread([this] { EncodeImages(); });
}

IgtlBridge::~IgtlBridge() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  volume_ready_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void IgtlBridge::Log(const std::string& line) const {
  if (log_) log_(line);
}

void IgtlBridge::PublishVolume(std::shared_ptr<const ioct::host::Volume> volume, std::uint64_t volume_id,
                               std::int64_t unix_ns) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (pending_) ++volumes_skipped_;
    pending_ = PendingVolume{std::move(volume), volume_id, unix_ns};
    volume_unix_ns_[volume_id] = unix_ns;
    while (volume_unix_ns_.size() > kKeptVolumeTimes) volume_unix_ns_.erase(volume_unix_ns_.begin());
  }
  volume_ready_.notify_all();
}

void IgtlBridge::EncodeImages() {
  for (;;) {
    PendingVolume next;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      volume_ready_.wait(lock, [this] { return stopping_ || pending_.has_value(); });
      if (stopping_) return;
      next = std::move(*pending_);
      pending_.reset();
      encoding_ = true;
    }
    try {
      VolumeImage image = MakeVolumeImage(std::move(next.volume), options_.image_downsample);
      server_->Publish(MakeMessage("IMAGE", kVolumeDevice, TimestampFromUnixNs(next.unix_ns),
                                   PackImageHeader(image.header), image.voxels, std::move(image.keep_alive)));
    } catch (const std::invalid_argument& error) {
      // A volume this factor cannot downsample (an axis shorter than it, or over 65535 voxels after it).
      if (!image_error_logged_)
        Log("igtl: no IMAGE of volume " + std::to_string(next.volume_id) + ": " + error.what());
      image_error_logged_ = true;
      const std::lock_guard<std::mutex> lock(mutex_);
      encoding_ = false;
      image_done_.notify_all();
      continue;
    }
    const std::lock_guard<std::mutex> lock(mutex_);
    ++images_sent_;
    encoding_ = false;
    image_done_.notify_all();
  }
}

std::uint64_t IgtlBridge::images_sent() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return images_sent_;
}

std::uint64_t IgtlBridge::volumes_skipped() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return volumes_skipped_;
}

std::uint64_t IgtlBridge::TimestampOf(std::uint64_t volume_id) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  const auto found = volume_unix_ns_.find(volume_id);
  return TimestampFromUnixNs(found != volume_unix_ns_.end() ? found->second : UnixNsNow());
}

void IgtlBridge::PublishState(const ioct::v1::ServiceState& state) {
  const std::uint64_t now = TimestampFromUnixNs(UnixNsNow());
  if (state.has_pose() && state.pose().volume_id() != sent_pose_volume_id_) {
    const ioct::v1::PoseEstimate& pose = state.pose();
    sent_pose_volume_id_ = pose.volume_id();
    const std::uint64_t timestamp = TimestampOf(pose.volume_id());
    const bool ok = pose.code() == "ok";
    if (ok) {
      const Eigen::Vector3d p_VN_um(pose.tip_v_um().x_um(), pose.tip_v_um().y_um(), pose.tip_v_um().z_um());
      const Eigen::Matrix3d R_VN = ioct::host::RotationVNFromAngles(pose.theta_z_rad(), pose.theta_y_rad());
      server_->Publish(MakeMessage("TRANSFORM", "NeedleTipToVolume", timestamp,
                                   PackTransform(NeedleTipToVolume(R_VN, p_VN_um))));
    }
    Status status;
    status.code = static_cast<std::uint16_t>(ok ? StatusCode::kOk : StatusCode::kNotFound);
    status.subcode = static_cast<std::int64_t>(pose.volume_id());
    status.error_name = pose.code();
    status.message = "volume " + std::to_string(pose.volume_id()) + ": " + pose.code() +
                     (pose.message().empty() ? "" : " (" + pose.message() + ")");
    server_->Publish(StatusMessage("NeedlePose", timestamp, status));
  }
  if (!sent_workflow_state_ || *sent_workflow_state_ != state.workflow_state()) {
    sent_workflow_state_ = state.workflow_state();
    server_->Publish(StringMessage("WorkflowState", now, state.workflow_state()));
  }
  std::string target;
  PointElement point;
  if (state.has_target()) {
    point.name = kTargetDevice;
    point.owner = kVolumeDevice;
    point.p_ras_mm = SlicerFromVolumeMm(
        {state.target_v_um().x_um(), state.target_v_um().y_um(), state.target_v_um().z_um()});
    std::ostringstream text;
    text.precision(17);
    text << point.p_ras_mm.transpose();
    target = text.str();
  }
  if (!sent_target_ || *sent_target_ != target) {
    sent_target_ = target;
    server_->Publish(MakeMessage(
        "POINT", kTargetDevice, now,
        PackPoints(state.has_target() ? std::vector<PointElement>{point} : std::vector<PointElement>{})));
  }
  for (const ioct::v1::ServiceFault& fault : state.faults()) {
    if (fault.host_ns() <= sent_fault_host_ns_) continue;
    sent_fault_host_ns_ = fault.host_ns();
    server_->Publish(StringMessage("ServiceFault", now, fault.code() + ": " + fault.message()));
  }
}

void IgtlBridge::PublishPlan(const std::vector<Eigen::Vector3d>& path_V_um) {
  PolyData poly;
  poly.points_ras_mm.reserve(path_V_um.size());
  for (const Eigen::Vector3d& p_V : path_V_um) poly.points_ras_mm.push_back(SlicerFromVolumeMm(p_V));
  if (!path_V_um.empty()) {
    poly.lines.emplace_back(path_V_um.size());
    for (std::size_t n = 0; n < path_V_um.size(); ++n) poly.lines[0][n] = static_cast<std::uint32_t>(n);
  }
  server_->Publish(MakeMessage("POLYDATA", "Plan", TimestampFromUnixNs(UnixNsNow()), PackPolyData(poly)));
}

void IgtlBridge::PublishRobotToVolume(const Eigen::Isometry3d& X_GR) {
  server_->Publish(MakeMessage("TRANSFORM", "RobotToVolume", TimestampFromUnixNs(UnixNsNow()),
                               PackTransform(RobotToVolume(X_GR))));
}

void IgtlBridge::PublishSafetyVerdict(const std::string& text) {
  server_->Publish(StringMessage("SafetyVerdict", TimestampFromUnixNs(UnixNsNow()), text));
}

void IgtlBridge::PublishNavigationResult(const std::string& text) {
  server_->Publish(StringMessage("NavigationResult", TimestampFromUnixNs(UnixNsNow()), text));
}

bool IgtlBridge::Drain(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    if (!image_done_.wait_until(lock, deadline, [this] { return !pending_ && !encoding_; })) return false;
  }
  const auto left =
      std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
  return server_->Drain(std::max(left, std::chrono::milliseconds(0)));
}

void IgtlBridge::Refuse(std::uint64_t client_id, const std::string& peer, std::uint16_t code,
                        const std::string& name, const std::string& message) {
  Log("igtl: " + peer + ": " + message);
  Status status;
  status.code = code;
  status.error_name = name;
  status.message = message;
  server_->SendTo(client_id, StatusMessage("CommandReply", TimestampFromUnixNs(UnixNsNow()), status));
}

void IgtlBridge::TakeCommands(std::vector<IgtlCommand>* commands) {
  std::vector<Received> received;
  server_->TakeReceived(&received);
  for (const Received& message : received) {
    IgtlCommand command{message.client_id, "igtl " + message.peer, {}};
    command.command.set_command_id(next_command_id_);
    std::string why;
    if (message.header.type == "POINT") {
      std::vector<PointElement> points;
      if (!UnpackPoints(message.content, &points, &why)) {
        Refuse(message.client_id, command.peer, static_cast<std::uint16_t>(StatusCode::kConfigurationError),
               "INVALID", "POINT " + message.header.device_name + " refused: " + why);
        continue;
      }
      const auto named = std::find_if(points.begin(), points.end(),
                                      [](const PointElement& p) { return p.name == kTargetDevice; });
      const PointElement* target = named != points.end() ? &*named
                                   : message.header.device_name == kTargetDevice && !points.empty()
                                       ? &points[0]
                                       : nullptr;
      if (target == nullptr) continue;  // another point list: not ours to act on
      const Eigen::Vector3d p_V_um = VolumeFromSlicerUm(target->p_ras_mm);
      ioct::v1::Point3Um* point = command.command.mutable_select_target()->mutable_target_v_um();
      point->set_x_um(p_V_um.x());
      point->set_y_um(p_V_um.y());
      point->set_z_um(p_V_um.z());
    } else if (message.header.type == "STRING" && message.header.device_name == kCommandDevice) {
      std::string text;
      if (!UnpackString(message.content, &text, &why)) {
        Refuse(message.client_id, command.peer, static_cast<std::uint16_t>(StatusCode::kConfigurationError),
               "INVALID", "STRING Command refused: " + why);
        continue;
      }
      const auto [word, rest] = SplitWord(text);
      const bool known = std::find_if(std::begin(kStringCommands), std::end(kStringCommands),
                                      [&](const char* c) { return word == c; }) != std::end(kStringCommands);
      if (!known) {
        Refuse(message.client_id, command.peer, static_cast<std::uint16_t>(StatusCode::kConfigurationError),
               "INVALID",
               "STRING command '" + word + "' is not known; known: abort, reject_plan, approve_plan");
        continue;
      }
      if (std::find(options_.string_commands.begin(), options_.string_commands.end(), word) ==
          options_.string_commands.end()) {
        Refuse(message.client_id, command.peer, static_cast<std::uint16_t>(StatusCode::kAccessDenied),
               "ACCESS_DENIED",
               "STRING command '" + word + "' is not allowed over OpenIGTLink (igtl.string_commands)");
        continue;
      }
      if (word == "abort") {
        command.command.mutable_abort()->set_reason(rest.empty() ? "abort from 3D Slicer" : rest);
      } else {
        const auto [id_text, reason] = SplitWord(rest);
        std::uint64_t plan_id = 0;
        if (!ParsePlanId(id_text, &plan_id)) {
          Refuse(message.client_id, command.peer, static_cast<std::uint16_t>(StatusCode::kConfigurationError),
                 "INVALID",
                 "STRING command '" + word + "' needs a plan id (a positive integer), got '" + id_text + "'");
          continue;
        }
        if (word == "approve_plan") {
          command.command.mutable_approve_plan()->set_plan_id(plan_id);
        } else {
          command.command.mutable_reject_plan()->set_plan_id(plan_id);
          command.command.mutable_reject_plan()->set_reason(reason);
        }
      }
    } else {
      continue;  // e.g. GET_ queries, another STRING device: nothing to act on
    }
    ++next_command_id_;
    commands->push_back(std::move(command));
  }
}

void IgtlBridge::Answer(const IgtlCommand& command, const ioct::v1::CommandReply& reply) {
  Status status;
  status.code = StatusCodeOf(reply.outcome());
  status.subcode = static_cast<std::int64_t>(command.command.command_id());
  std::string name = ioct::v1::CommandOutcome_Name(reply.outcome());
  if (name.rfind("COMMAND_OUTCOME_", 0) == 0) name = name.substr(16);
  status.error_name = name;
  status.message = reply.message();
  server_->SendTo(command.client_id, StatusMessage("CommandReply", TimestampFromUnixNs(UnixNsNow()), status));
}

}  // namespace ioct::host::service::igtl
