// ioct-hostd: the host service as its own long-running process (issue 13, docs/host_service.md).
//   ioct-hostd --config FILE [--replay PATH] [--replay-once] [--replay-rate-hz R]
// Serves the operator API (operator.proto) on operator.listen. With a replay it plays recorded volumes as
// a microscope would stream them, estimates each volume's needle pose and publishes it with its images.
// Motion commands are refused while no navigation session drives a controller (this build has none).
// Exit status: 0 after SIGTERM or SIGINT (the log says which), 2 for bad usage, a bad config or a start-up
// failure (the error on stderr), 1 for an unexpected error while running.

#include <pthread.h>
#include <signal.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <deque>
#include <exception>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "ioct/host/allocator_tuning.h"
#include "ioct/host/intensity_bscan_classifier.h"
#include "ioct/host/needle_pose.h"
#include "ioct/host/service/hostd_config.h"
#include "ioct/host/service/operator_images.h"
#include "ioct/host/service/operator_server.h"
#include "ioct/host/service/volume_replay.h"
#include "ioct/host/workflow.h"
#include "ioct/proto/approval_token.h"

namespace {

namespace service = ioct::host::service;
using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "usage: ioct-hostd --config FILE [--replay PATH] [--replay-once] [--replay-rate-hz R]\n"
    "  --config FILE       the service's JSON config (docs/host_service.md, \"ioct-hostd\")\n"
    "  --replay PATH       serve the recorded volumes of PATH (a .nrrd/.nhdr/.npz/.vol file or a directory\n"
    "                      of them, in name order) instead of the config's microscope\n"
    "  --replay-once       play the files once (default: in a loop)\n"
    "  --replay-rate-hz R  volumes per second, (0, 1000] (default: the config's replay.rate_hz, or 2)\n"
    "  --help              this text\n"
    "Ends cleanly on SIGTERM or SIGINT (exit 0); a bad config exits 2 with the error.\n";

struct UsageError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

struct Arguments {
  std::string config;
  std::optional<std::string> replay;
  bool replay_once = false;
  std::optional<double> replay_rate_hz;
  bool help = false;
};

Arguments Parse(int argc, char** argv) {
  Arguments arguments;
  for (int n = 1; n < argc; ++n) {
    const std::string flag = argv[n];
    auto value = [&]() -> std::string {
      if (n + 1 >= argc) throw UsageError(flag + " needs a value");
      return argv[++n];
    };
    if (flag == "--help" || flag == "-h") {
      arguments.help = true;
    } else if (flag == "--config") {
      arguments.config = value();
    } else if (flag == "--replay") {
      arguments.replay = value();
    } else if (flag == "--replay-once") {
      arguments.replay_once = true;
    } else if (flag == "--replay-rate-hz") {
      const std::string text = value();
      std::size_t used = 0;
      double rate = 0.0;
      try {
        rate = std::stod(text, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != text.size() || !std::isfinite(rate) || rate <= 0.0 || rate > 1000.0)
        throw UsageError("--replay-rate-hz " + text + ": expected a number in (0, 1000]");
      arguments.replay_rate_hz = rate;
    } else {
      throw UsageError("unknown argument '" + flag + "'");
    }
  }
  if (!arguments.help && arguments.config.empty()) throw UsageError("--config FILE is required");
  return arguments;
}

// One line per event on stderr and, when configured, appended to the log file. Thread-safe.
class Log {
 public:
  void OpenFile(const std::string& path) {
    file_.open(path, std::ios::app);
    if (!file_) throw std::invalid_argument("log.file: " + path + ": cannot open for appending");
  }
  void operator()(const std::string& line) {
    const auto now = std::chrono::system_clock::now();
    const std::time_t seconds = std::chrono::system_clock::to_time_t(now);
    const long long ms =
        std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
    std::tm utc{};
    gmtime_r(&seconds, &utc);
    char stamp[96];
    std::snprintf(stamp, sizeof(stamp), "%04d-%02d-%02dT%02d:%02d:%02d.%03lldZ", utc.tm_year + 1900, utc.tm_mon + 1,
                  utc.tm_mday, utc.tm_hour, utc.tm_min, utc.tm_sec, ms);
    const std::lock_guard<std::mutex> lock(mutex_);
    std::cerr << stamp << " ioct-hostd: " << line << std::endl;
    if (file_) file_ << stamp << " ioct-hostd: " << line << std::endl;
  }

 private:
  std::mutex mutex_;
  std::ofstream file_;
};

std::int64_t HostNs(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

void SetPoint(const Eigen::Vector3d& p, ioct::v1::Point3Um* point) {
  point->set_x_um(p.x());
  point->set_y_um(p.y());
  point->set_z_um(p.z());
}

// What the acquisition thread hands to the service loop per volume.
struct VolumeResult {
  ioct::v1::VolumeInfo volume;
  ioct::v1::PoseEstimate pose;
  std::shared_ptr<const service::ImageSnapshot> images;
  ioct::host::VolumeGeometry geometry;
};

// The acquisition thread's output, read by the service loop.
struct Mailbox {
  std::mutex mutex;
  std::deque<VolumeResult> results;
  std::deque<ioct::v1::ServiceFault> faults;
  std::optional<std::string> finished;  // why the source stopped serving volumes
};

ioct::v1::PoseEstimate PoseMessage(const ioct::host::NeedlePose& pose, std::uint64_t volume_id, double estimate_ms) {
  ioct::v1::PoseEstimate out;
  out.set_volume_id(volume_id);
  out.set_code(ioct::host::PoseCodeName(pose.code));
  out.set_message(pose.message);
  out.set_estimate_ms(estimate_ms);
  if (!pose.ok()) return out;
  SetPoint(pose.p_VN_um, out.mutable_tip_v_um());
  SetPoint(pose.p_VN_geometric_um, out.mutable_tip_geometric_v_um());
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out.add_tip_covariance_v_um2(pose.tip_covariance_um2(r, c));
  out.set_theta_z_rad(pose.theta_z_rad);
  out.set_theta_y_rad(pose.theta_y_rad);
  out.set_theta_z_sigma_rad(pose.theta_z_sigma_rad);
  out.set_theta_y_sigma_rad(pose.theta_y_sigma_rad);
  SetPoint(pose.direction_V, out.mutable_direction_v());
  out.set_ilm_found_at_tip(pose.ilm_found_at_tip);
  out.set_ilm_depth_at_tip_um(pose.ilm_depth_at_tip_um);
  return out;
}

// Acquires, estimates and posts every volume until the source stops (finished or RequestStop()).
void Acquisition(service::VolumeReplay* replay, ioct::host::NeedlePoseEstimator* estimator, Mailbox* mailbox,
                 service::OperatorServer* server, Log* log) {
  ioct::host::Volume volume;
  ioct::host::NeedlePose pose;
  std::size_t skipped_seen = 0;
  for (;;) {
    std::string why;
    const bool got = replay->Acquire(&volume, nullptr, &why);
    {
      const std::lock_guard<std::mutex> lock(mailbox->mutex);
      for (; skipped_seen < replay->skipped().size(); ++skipped_seen) {
        ioct::v1::ServiceFault fault;
        fault.set_code("REPLAY_FILE_UNREADABLE");
        fault.set_message(replay->skipped()[skipped_seen].Describe());  // logged by the replay
        fault.set_host_ns(HostNs(Clock::now()));
        mailbox->faults.push_back(std::move(fault));
      }
      if (!got) mailbox->finished = why;
    }
    if (!got) {
      server->Wake();
      return;
    }
    const service::ReplayedVolume& served = replay->last();
    const auto start = Clock::now();
    estimator->Estimate(volume, nullptr, &pose);
    const double estimate_ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
    VolumeResult result;
    ioct::v1::VolumeInfo& info = result.volume;
    const ioct::host::VolumeGeometry& g = volume.geometry();
    info.set_volume_id(served.volume_id);
    info.set_source("replay:" + served.file);
    info.set_has_acquisition_time(false);  // recorded files carry none
    info.set_received_host_ns(HostNs(served.served));
    info.set_ascan_count(static_cast<std::uint32_t>(g.ascan_count));
    info.set_bscan_count(static_cast<std::uint32_t>(g.bscan_count));
    info.set_samples_per_ascan(static_cast<std::uint32_t>(g.samples_per_ascan));
    info.set_spacing_x_um(g.spacing_x_um);
    info.set_spacing_y_um(g.spacing_y_um);
    info.set_spacing_z_um(g.spacing_z_um);
    for (int j : volume.LostBScans()) info.add_lost_bscans(static_cast<std::uint32_t>(j));
    result.pose = PoseMessage(pose, served.volume_id, estimate_ms);
    result.images = std::make_shared<const service::ImageSnapshot>(
        service::SnapshotFromEstimate(*estimator, volume, pose, served.volume_id));
    result.geometry = g;
    std::ostringstream line;
    line << "volume " << served.volume_id << " (" << served.file << "): pose " << ioct::host::PoseCodeName(pose.code);
    if (pose.ok()) {
      line << ", tip (" << pose.p_VN_um.x() << ", " << pose.p_VN_um.y() << ", " << pose.p_VN_um.z() << ") um in V";
    } else {
      line << " (" << pose.message << ")";
    }
    line << ", " << estimate_ms << " ms";
    (*log)(line.str());
    {
      const std::lock_guard<std::mutex> lock(mailbox->mutex);
      mailbox->results.push_back(std::move(result));
    }
    server->Wake();
  }
}

ioct::v1::CommandReply Outcome(std::uint64_t id, ioct::v1::CommandOutcome outcome, const std::string& message) {
  ioct::v1::CommandReply reply;
  reply.set_command_id(id);
  reply.set_ok(outcome == ioct::v1::COMMAND_OUTCOME_DONE);
  reply.set_outcome(outcome);
  reply.set_message(message);
  return reply;
}

// The service loop's state: the workflow, the latest volume, pose and images, and the target.
class ReplayService {
 public:
  ReplayService(const service::HostdConfig& config, Log* log)
      : config_(config), log_(log), workflow_([log](const std::string& line) { (*log)(line); }) {
    state_.set_mode("replay");
    ioct::v1::ControllerSummary* controller = state_.mutable_controller();
    controller->set_configured(config.controller.has_value());
    controller->set_connected(false);
    controller->set_message(config.controller ? "controller " + config.controller->endpoint +
                                                    " configured, but this ioct-hostd has no navigation session "
                                                    "to drive it: not connected"
                                              : "no controller configured (replay)");
    ioct::v1::ClockOffset* offset = state_.mutable_clock_offset();
    offset->set_known(false);
    offset->set_method("none: replayed files carry no acquisition time (NRRD, .npz and .vol hold none)");
    (void)workflow_.Handle(ioct::host::WorkflowEvent::kStart, 0, "replay of " + config.replay->path);
  }

  // Applies what the acquisition thread posted; true when the state changed.
  bool TakeMail(Mailbox* mailbox) {
    std::deque<VolumeResult> results;
    std::deque<ioct::v1::ServiceFault> faults;
    std::optional<std::string> finished;
    {
      const std::lock_guard<std::mutex> lock(mailbox->mutex);
      results.swap(mailbox->results);
      faults.swap(mailbox->faults);
      finished = mailbox->finished;
    }
    bool changed = !results.empty() || !faults.empty();
    for (VolumeResult& result : results) {
      using ioct::host::WorkflowEvent;
      using ioct::host::WorkflowState;
      if (workflow_.state() == WorkflowState::kAcquire) {
        (void)workflow_.Handle(WorkflowEvent::kVolumeAcquired, 0, "volume " + std::to_string(result.volume.volume_id()));
      }
      if (workflow_.state() == WorkflowState::kEstimate) {
        const bool ok = result.pose.code() == "ok";
        (void)workflow_.Handle(ok ? WorkflowEvent::kPoseEstimated : WorkflowEvent::kPoseFailed, 0,
                               "volume " + std::to_string(result.volume.volume_id()) + ": " + result.pose.code());
      }
      *state_.mutable_volume() = std::move(result.volume);
      *state_.mutable_pose() = std::move(result.pose);
      state_.set_volumes_received(state_.volumes_received() + 1);
      images_ = std::move(result.images);
      geometry_ = result.geometry;
    }
    for (ioct::v1::ServiceFault& fault : faults) *state_.add_faults() = std::move(fault);
    constexpr int kMaxFaults = 16;
    while (state_.faults_size() > kMaxFaults) state_.mutable_faults()->DeleteSubrange(0, 1);
    if (finished && !state_.source_finished()) {
      state_.set_source_finished(true);
      (*log_)(*finished + "; the service goes on (operator API, last images)");
      changed = true;
    }
    return changed;
  }

  // Answers one command; true when the state changed.
  bool Handle(const service::ReceivedCommand& received, service::OperatorServer* server) {
    const ioct::v1::OperatorCommand& command = received.command;
    const std::uint64_t id = command.command_id();
    using Body = ioct::v1::OperatorCommand::BodyCase;
    ioct::v1::CommandReply reply;
    bool changed = false;
    if (id == 0) {
      reply = Outcome(id, ioct::v1::COMMAND_OUTCOME_INVALID, "command_id 0: accepted ids are > 0");
    } else {
      switch (command.body_case()) {
        case Body::kImage:
          reply = Image(id, command.image());
          break;
        case Body::kSelectTarget:
          reply = SelectTarget(id, command.select_target(), &changed);
          break;
        case Body::kAbort:
          reply = Abort(id, command.abort().reason(), &changed);
          break;
        case Body::kApprovePlan:
        case Body::kCalibrate:
        case Body::kRetract:
          reply = Outcome(id, ioct::v1::COMMAND_OUTCOME_REFUSED, MotionRefusal());
          break;
        case Body::kRejectPlan:
          reply = Outcome(id, ioct::v1::COMMAND_OUTCOME_REFUSED,
                          "no plan " + std::to_string(command.reject_plan().plan_id()) +
                              " is waiting for approval (no plans without a controller)");
          break;
        default:
          reply = Outcome(id, ioct::v1::COMMAND_OUTCOME_INVALID, "command without a body");
      }
    }
    if (command.body_case() != Body::kImage || !reply.ok()) {
      (*log_)("command " + std::to_string(id) + " from " + received.peer + " (" + BodyName(command) + "): " +
              (reply.ok() ? "done" : "not done") + ": " + reply.message());
    }
    server->Reply(received.client_id, reply);
    return changed;
  }

  ioct::v1::ServiceState& NextState() {
    state_.set_sequence(state_.sequence() + 1);
    state_.set_workflow_state(ioct::host::WorkflowStateName(workflow_.state()));
    state_.set_host_ns(HostNs(Clock::now()));
    return state_;
  }

 private:
  static std::string BodyName(const ioct::v1::OperatorCommand& command) {
    using Body = ioct::v1::OperatorCommand::BodyCase;
    switch (command.body_case()) {
      case Body::kSelectTarget: return "select_target";
      case Body::kApprovePlan: return "approve_plan " + std::to_string(command.approve_plan().plan_id());
      case Body::kRejectPlan: return "reject_plan " + std::to_string(command.reject_plan().plan_id());
      case Body::kAbort: return "abort";
      case Body::kCalibrate: return "calibrate";
      case Body::kRetract: return "retract";
      case Body::kImage: return "image";
      default: return "empty";
    }
  }

  std::string MotionRefusal() const {
    if (!config_.controller)
      return "refused: no controller is configured (controller.endpoint), so nothing can move; ioct-hostd is "
             "serving a replay";
    return "refused: controller " + config_.controller->endpoint +
           " is configured, but this ioct-hostd has no navigation session to drive it yet";
  }

  ioct::v1::CommandReply Image(std::uint64_t id, const ioct::v1::ImageRequest& request) const {
    if (!images_) return Outcome(id, ioct::v1::COMMAND_OUTCOME_UNAVAILABLE, "no volume has been processed yet");
    ioct::v1::CommandReply reply = Outcome(id, ioct::v1::COMMAND_OUTCOME_DONE, "");
    std::string why;
    if (!service::MakeOperatorImage(*images_, request, reply.mutable_image(), &why)) {
      const bool invalid = request.max_width_px() > service::kMaxOperatorImageWidthPx ||
                           (request.kind() != ioct::v1::IMAGE_KIND_AXIAL_PROJECTION &&
                            request.kind() != ioct::v1::IMAGE_KIND_VIRTUAL_BSCAN);
      return Outcome(id, invalid ? ioct::v1::COMMAND_OUTCOME_INVALID : ioct::v1::COMMAND_OUTCOME_UNAVAILABLE, why);
    }
    reply.set_message("volume " + std::to_string(reply.image().volume_id()) + ", " +
                      std::to_string(reply.image().width_px()) + " x " + std::to_string(reply.image().height_px()) +
                      " px");
    return reply;
  }

  ioct::v1::CommandReply SelectTarget(std::uint64_t id, const ioct::v1::SelectTarget& select, bool* changed) {
    if (workflow_.state() != ioct::host::WorkflowState::kWaitForTarget)
      return Outcome(id, ioct::v1::COMMAND_OUTCOME_REFUSED,
                     std::string("no target can be picked in workflow state ") +
                         ioct::host::WorkflowStateName(workflow_.state()) + " (a needle pose comes first)");
    Eigen::Vector3d p_V_um;
    if (select.has_target_v_um()) {
      p_V_um = {select.target_v_um().x_um(), select.target_v_um().y_um(), select.target_v_um().z_um()};
      const Eigen::Vector3d extent_um((geometry_.ascan_count - 1) * geometry_.spacing_x_um,
                                      (geometry_.bscan_count - 1) * geometry_.spacing_y_um,
                                      (geometry_.samples_per_ascan - 1) * geometry_.spacing_z_um);
      if (!p_V_um.allFinite() || (p_V_um.array() < 0.0).any() || (p_V_um.array() > extent_um.array()).any()) {
        std::ostringstream out;
        out << "target (" << p_V_um.x() << ", " << p_V_um.y() << ", " << p_V_um.z()
            << ") um is outside the volume; accepted: [0, " << extent_um.x() << "] x [0, " << extent_um.y()
            << "] x [0, " << extent_um.z() << "] um in V";
        return Outcome(id, ioct::v1::COMMAND_OUTCOME_INVALID, out.str());
      }
    } else if (select.has_bscan_pixel()) {
      std::string why;
      if (!service::VolumePointFromBScanPixel(*images_, select.bscan_pixel(), &p_V_um, &why))
        return Outcome(id, ioct::v1::COMMAND_OUTCOME_INVALID, why);
    } else {
      return Outcome(id, ioct::v1::COMMAND_OUTCOME_INVALID, "select_target without target_V_um or bscan_pixel");
    }
    state_.set_has_target(true);
    SetPoint(p_V_um, state_.mutable_target_v_um());
    *changed = true;
    std::ostringstream out;
    out << "target (" << p_V_um.x() << ", " << p_V_um.y() << ", " << p_V_um.z()
        << ") um in V recorded; no plan: without a controller the volume is not registered to a robot";
    ioct::v1::CommandReply reply = Outcome(id, ioct::v1::COMMAND_OUTCOME_DONE, out.str());
    SetPoint(p_V_um, reply.mutable_target_v_um());
    return reply;
  }

  ioct::v1::CommandReply Abort(std::uint64_t id, const std::string& reason, bool* changed) {
    if (workflow_.state() == ioct::host::WorkflowState::kAborted)
      return Outcome(id, ioct::v1::COMMAND_OUTCOME_DONE, "already aborted");
    (void)workflow_.Handle(ioct::host::WorkflowEvent::kAbort, 0, "operator: " + reason);
    state_.set_has_target(false);
    state_.clear_target_v_um();
    *changed = true;
    return Outcome(id, ioct::v1::COMMAND_OUTCOME_DONE,
                   "aborted (" + reason + "); no motion was in progress: no controller is driven");
  }

  const service::HostdConfig& config_;
  Log* log_;
  ioct::host::WorkflowStateMachine workflow_;
  ioct::v1::ServiceState state_;
  std::shared_ptr<const service::ImageSnapshot> images_;
  ioct::host::VolumeGeometry geometry_;
};

// Checks the parts of the config that need files or devices, in the order a reader of the config expects.
std::unique_ptr<ioct::host::NeedlePoseEstimator> MakeEstimator(const service::ModelsConfig& models) {
  try {
    ioct::host::NeedlePoseOptions options;
    options.threads = models.threads;
    options.fit_tip_in_volume = models.fit_tip_in_volume;
    return std::make_unique<ioct::host::NeedlePoseEstimator>(ioct::host::MakeSegmenter(models.ProjectionOptions()),
                                                             ioct::host::MakeBScanClasses(models.BScanOptions()),
                                                             options);
  } catch (const std::exception& error) {
    throw std::invalid_argument(std::string("models: ") + error.what());
  }
}

int Run(const Arguments& arguments) {
  service::HostdConfig config = service::LoadHostdConfig(arguments.config);
  if (arguments.replay) {
    service::ReplayConfig replay = config.replay.value_or(service::ReplayConfig{});
    replay.path = *arguments.replay;
    config.replay = replay;
    config.microscope.reset();  // the command line's replay replaces a configured microscope
  }
  if ((arguments.replay_once || arguments.replay_rate_hz) && !config.replay)
    throw UsageError("--replay-once and --replay-rate-hz need a replay (--replay PATH or replay.path)");
  if (arguments.replay_once) config.replay->once = true;
  if (arguments.replay_rate_hz) config.replay->rate_hz = *arguments.replay_rate_hz;
  config.Validate();
  if (!config.replay)
    throw std::invalid_argument("microscope.endpoint: this ioct-hostd serves replays only (the live microscope "
                                "comes with the navigation session); accepted: replay.path or --replay PATH");
  if (!config.approval.key_file.empty()) {
    try {
      (void)ioct::proto::ApprovalKey::FromFile(config.approval.key_file);
    } catch (const std::exception& error) {
      throw std::invalid_argument(std::string("approval.key_file: ") + error.what());
    }
  }

  Log log;
  if (!config.log.file.empty()) log.OpenFile(config.log.file);
  // SIGTERM and SIGINT go to one thread that waits for them (sigwait), so that every other thread, started
  // after this, has them blocked and the stop is handled in ordinary code.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  service::VolumeReplayOptions replay_options;
  replay_options.path = config.replay->path;
  replay_options.rate_hz = config.replay->rate_hz;
  replay_options.once = config.replay->once;
  service::VolumeReplay replay(replay_options, [&log](const std::string& line) { log(line); });
  auto estimator = MakeEstimator(config.models);
  service::OperatorServerOptions server_options;
  server_options.endpoint = config.operator_api.listen;
  server_options.max_clients = config.operator_api.max_clients;
  std::unique_ptr<service::OperatorServer> server;
  try {
    server = std::make_unique<service::OperatorServer>(server_options, [&log](const std::string& line) { log(line); });
  } catch (const std::exception& error) {
    throw std::invalid_argument(std::string("operator.listen: ") + error.what());
  }
  log("started: operator API listening on " + server->endpoint() + "; replay of " +
      std::to_string(replay.files().size()) + " file(s) from " + config.replay->path + " at " +
      std::to_string(config.replay->rate_hz) + " Hz" + (config.replay->once ? ", once" : ", in a loop") +
      "; clock offset: none (replayed files carry no acquisition time)");
  if (config.controller)
    log("controller " + config.controller->endpoint + " configured but not driven: no navigation session in "
        "this build; motion commands are refused");

  std::atomic<int> stop_signal{0};
  std::thread signals([&] {
    int signal_number = 0;
    if (sigwait(&stop_signals, &signal_number) == 0) stop_signal = signal_number;
    server->Wake();
  });
  Mailbox mailbox;
  ReplayService loop(config, &log);
  std::thread acquisition(Acquisition, &replay, estimator.get(), &mailbox, server.get(), &log);

  server->PublishState(loop.NextState());
  auto last_publish = Clock::now();
  const auto period = config.operator_api.state_period;
  std::vector<service::ReceivedCommand> commands;
  while (stop_signal == 0) {
    commands.clear();
    (void)server->WaitForCommands(std::min<std::chrono::milliseconds>(period, std::chrono::milliseconds(100)),
                                  &commands);
    bool changed = loop.TakeMail(&mailbox);
    for (const service::ReceivedCommand& command : commands) changed = loop.Handle(command, server.get()) || changed;
    if (changed || Clock::now() - last_publish >= period) {
      server->PublishState(loop.NextState());
      last_publish = Clock::now();
    }
  }
  log(std::string("stopping: ") + (stop_signal == SIGTERM ? "SIGTERM" : "SIGINT") + " received");
  replay.RequestStop();
  acquisition.join();
  signals.join();
  server.reset();
  log("stopped");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (const auto tuning = ioct::host::TuneAllocatorForLargeBuffers(); !tuning.applied)
    std::cerr << "ioct-hostd: warning: " << tuning.message << "\n";
  try {
    const Arguments arguments = Parse(argc, argv);
    if (arguments.help) {
      std::cout << kUsage;
      return 0;
    }
    return Run(arguments);
  } catch (const UsageError& error) {
    std::cerr << "ioct-hostd: " << error.what() << "\n" << kUsage;
    return 2;
  } catch (const std::invalid_argument& error) {
    std::cerr << "ioct-hostd: " << error.what() << "\n";
    return 2;
  } catch (const std::exception& error) {
    std::cerr << "ioct-hostd: error: " << error.what() << "\n";
    return 1;
  }
}
