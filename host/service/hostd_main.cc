// ioct-hostd: the host service as its own long-running process (issue 13, docs/host_service.md).
//   ioct-hostd --config FILE [--replay PATH] [--replay-once] [--replay-rate-hz R] [--igtl tcp:HOST:PORT]
// Serves the operator API (operator.proto) on operator.listen. With a replay it plays recorded volumes as
// a microscope would stream them, estimates each volume's needle pose and publishes it with its images.
// With --igtl (or the igtl key) it also serves 3D Slicer over OpenIGTLink (igtl_bridge.h, docs/slicer.md).
// With microscope.endpoint and controller.endpoint (live mode) it runs the navigation session on them
// (live_service.h): start_navigation, select_target, approve_plan / reject_plan, abort over the operator
// API, Abort to the controller on an operator abort, a lost operator during motion and SIGTERM.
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
#include "ioct/host/service/igtl_bridge.h"
#include "ioct/host/service/live_service.h"
#include "ioct/host/service/operator_images.h"
#include "ioct/host/service/operator_server.h"
#include "ioct/host/service/replay_service.h"
#include "ioct/host/service/volume_replay.h"
#include "ioct/host/workflow.h"
#include "ioct/proto/approval_token.h"
#include "ioct/proto/connection.h"

namespace {

namespace service = ioct::host::service;
using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "usage: ioct-hostd --config FILE [--replay PATH] [--replay-once] [--replay-rate-hz R]\n"
    "                  [--igtl tcp:HOST:PORT]\n"
    "  --config FILE       the service's JSON config (docs/host_service.md, \"ioct-hostd\")\n"
    "  --replay PATH       serve the recorded volumes of PATH (a .nrrd/.nhdr/.npz/.vol file or a directory\n"
    "                      of them, in name order) instead of the config's microscope\n"
    "  --replay-once       play the files once (default: in a loop)\n"
    "  --replay-rate-hz R  volumes per second, (0, 1000] (default: the config's replay.rate_hz, or 2)\n"
    "  --igtl tcp:HOST:PORT  serve 3D Slicer over OpenIGTLink there (sets igtl.listen; docs/slicer.md)\n"
    "  --help              this text\n"
    "With microscope.endpoint and controller.endpoint in the config (and no --replay) it navigates (live\n"
    "mode: start_navigation over the operator API; docs/host_service.md, \"Live mode\").\n"
    "Ends cleanly on SIGTERM or SIGINT (exit 0); a bad config exits 2 with the error.\n";

struct UsageError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

struct Arguments {
  std::string config;
  std::optional<std::string> replay;
  bool replay_once = false;
  std::optional<double> replay_rate_hz;
  std::optional<std::string> igtl;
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
    } else if (flag == "--igtl") {
      arguments.igtl = value();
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
    std::snprintf(stamp, sizeof(stamp), "%04d-%02d-%02dT%02d:%02d:%02d.%03lldZ", utc.tm_year + 1900,
                  utc.tm_mon + 1, utc.tm_mday, utc.tm_hour, utc.tm_min, utc.tm_sec, ms);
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

// The acquisition thread's output, read by the service loop.
struct Mailbox {
  std::mutex mutex;
  std::deque<service::VolumeResult> results;
  std::deque<ioct::v1::ServiceFault> faults;
  std::optional<std::string> finished;  // why the source stopped serving volumes
};

// Acquires, estimates and posts every volume until the source stops (finished or RequestStop()).
// With the 3D Slicer bridge, each complete volume is handed to it before the estimate (its IMAGE is made on
// the bridge's thread); a volume the bridge still holds is not overwritten: the next one gets new memory.
void Acquisition(service::VolumeReplay* replay, ioct::host::NeedlePoseEstimator* estimator, Mailbox* mailbox,
                 service::OperatorServer* server, service::igtl::IgtlBridge* igtl, Log* log) {
  auto shared_volume = std::make_shared<ioct::host::Volume>();
  ioct::host::NeedlePose pose;
  std::size_t skipped_seen = 0;
  for (;;) {
    std::string why;
    if (shared_volume.use_count() > 1) shared_volume = std::make_shared<ioct::host::Volume>();
    ioct::host::Volume& volume = *shared_volume;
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
    if (igtl != nullptr)
      igtl->PublishVolume(shared_volume, served.volume_id,
                          std::chrono::duration_cast<std::chrono::nanoseconds>(
                              std::chrono::system_clock::now().time_since_epoch())
                              .count());
    const auto start = Clock::now();
    estimator->Estimate(volume, nullptr, &pose);
    const double estimate_ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
    service::VolumeResult result = service::MakeReplayResult(served, volume, *estimator, pose, estimate_ms);
    std::ostringstream line;
    line << "volume " << served.volume_id << " (" << served.file << "): pose "
         << ioct::host::PoseCodeName(pose.code);
    if (pose.ok()) {
      line << ", tip (" << pose.p_VN_um.x() << ", " << pose.p_VN_um.y() << ", " << pose.p_VN_um.z()
           << ") um in V";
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

// Applies what the acquisition thread posted; true when the state changed.
bool TakeMail(Mailbox* mailbox, service::ReplayService* loop) {
  std::deque<service::VolumeResult> results;
  std::deque<ioct::v1::ServiceFault> faults;
  std::optional<std::string> finished;
  {
    const std::lock_guard<std::mutex> lock(mailbox->mutex);
    results.swap(mailbox->results);
    faults.swap(mailbox->faults);
    finished.swap(mailbox->finished);  // taken once
  }
  for (service::VolumeResult& result : results) loop->AddVolume(std::move(result));
  for (ioct::v1::ServiceFault& fault : faults) loop->AddFault(std::move(fault));
  if (finished) loop->SourceFinished(*finished);
  return !results.empty() || !faults.empty() || finished.has_value();
}

std::unique_ptr<service::OperatorServer> StartOperatorServer(const service::HostdConfig& config, Log* log) {
  service::OperatorServerOptions server_options;
  server_options.endpoint = config.operator_api.listen;
  server_options.max_clients = config.operator_api.max_clients;
  try {
    return std::make_unique<service::OperatorServer>(server_options,
                                                     [log](const std::string& line) { (*log)(line); });
  } catch (const std::exception& error) {
    throw std::invalid_argument(std::string("operator.listen: ") + error.what());
  }
}

// Live mode: the navigation session on the configured microscope and controller (live_service.h).
// The thread that waits for SIGTERM / SIGINT (blocked in every other thread, see Run), stores which came
// in `stop_signal` and wakes the service loop.
std::thread StopSignalThread(sigset_t* stop_signals, std::atomic<int>* stop_signal,
                             service::OperatorServer* server) {
  return std::thread([=] {
    int signal_number = 0;
    if (sigwait(stop_signals, &signal_number) == 0) *stop_signal = signal_number;
    server->Wake();
  });
}

int RunLive(const service::HostdConfig& config, sigset_t* stop_signals) {
  if (!config.controller)
    throw std::invalid_argument(
        "controller.endpoint: missing; accepted: the motion controller's endpoint (required with "
        "microscope.endpoint: the live mode navigates)");
  if (config.igtl)
    throw std::invalid_argument(
        "igtl: not served in live mode by this build; accepted: igtl with a replay (--replay PATH)");
  Log log;
  if (!config.log.file.empty()) log.OpenFile(config.log.file);
  std::unique_ptr<service::OperatorServer> server = StartOperatorServer(config, &log);
  std::atomic<bool> dirty{true};
  // Destroyed before the server: its threads wake the server.
  auto live = std::make_unique<service::LiveService>(
      config, [&log](const std::string& line) { log(line); },
      [&] {
        dirty = true;
        server->Wake();
      });
  log("started: operator API listening on " + server->endpoint() + "; live: microscope on " +
      live->microscope_endpoint() + ", controller " + config.controller->endpoint +
      "; start a navigation with start_navigation");
  std::atomic<int> stop_signal{0};
  std::thread signals = StopSignalThread(stop_signals, &stop_signal, server.get());
  auto last_publish = Clock::now() - config.operator_api.state_period;
  std::vector<service::ReceivedCommand> commands;
  while (stop_signal == 0) {
    commands.clear();
    (void)server->WaitForCommands(
        std::min<std::chrono::milliseconds>(config.operator_api.state_period, std::chrono::milliseconds(100)),
        &commands);
    bool changed = dirty.exchange(false);
    for (const service::ReceivedCommand& command : commands)
      server->Reply(command.client_id,
                    live->Handle(command.command, command.client_id, command.peer, &changed));
    live->Watch([&](std::uint64_t client) { return server->client_connected(client); });
    if (changed || Clock::now() - last_publish >= config.operator_api.state_period) {
      server->PublishState(live->NextState(HostNs(Clock::now())));
      last_publish = Clock::now();
    }
  }
  const std::string signal_name = stop_signal == SIGTERM ? "SIGTERM" : "SIGINT";
  log("stopping: " + signal_name + " received");
  live->Stop(signal_name + " received");
  signals.join();
  live.reset();
  server.reset();
  log("stopped");
  return 0;
}

int Run(const Arguments& arguments) {
  // SIGTERM and SIGINT go to one thread that waits for them (sigwait), so that every other thread, started
  // after this, has them blocked and the stop is handled in ordinary code. Blocked from the start: a signal
  // during start-up waits, and ends the service cleanly as soon as it runs.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
  service::HostdConfig config = service::LoadHostdConfig(arguments.config);
  if (arguments.replay) {
    service::ReplayConfig replay = config.replay.value_or(service::ReplayConfig{});
    replay.path = *arguments.replay;
    config.replay = replay;
    config.microscope.reset();  // the command line's replay replaces a configured microscope
  }
  if ((arguments.replay_once || arguments.replay_rate_hz) && !config.replay)
    throw UsageError("--replay-once and --replay-rate-hz need a replay (--replay PATH or replay.path)");
  if (arguments.igtl) {
    service::IgtlConfig igtl = config.igtl.value_or(service::IgtlConfig{});
    const auto parsed = ioct::proto::Endpoint::Parse(*arguments.igtl);
    if (!parsed.ok() || parsed.value().kind != ioct::proto::Endpoint::Kind::kTcp)
      throw UsageError("--igtl " + *arguments.igtl + ": expected tcp:HOST:PORT");
    igtl.listen = *arguments.igtl;
    config.igtl = igtl;
  }
  if (arguments.replay_once) config.replay->once = true;
  if (arguments.replay_rate_hz) config.replay->rate_hz = *arguments.replay_rate_hz;
  config.Validate();
  if (!config.replay) return RunLive(config, &stop_signals);
  if (!config.approval.key_file.empty()) (void)config.approval.LoadKey();

  Log log;
  if (!config.log.file.empty()) log.OpenFile(config.log.file);
  service::VolumeReplayOptions replay_options;
  replay_options.path = config.replay->path;
  replay_options.rate_hz = config.replay->rate_hz;
  replay_options.once = config.replay->once;
  service::VolumeReplay replay(replay_options, [&log](const std::string& line) { log(line); });
  auto estimator = config.models.MakePoseEstimator();
  std::unique_ptr<service::OperatorServer> server = StartOperatorServer(config, &log);
  std::unique_ptr<service::igtl::IgtlBridge> igtl;
  if (config.igtl) {
    service::igtl::IgtlBridgeOptions igtl_options;
    igtl_options.server.endpoint = config.igtl->listen;
    igtl_options.server.max_clients = config.igtl->max_clients;
    igtl_options.server.max_queued_bytes = static_cast<std::size_t>(config.igtl->send_queue_mib) << 20;
    igtl_options.image_downsample = config.igtl->image_downsample;
    igtl_options.string_commands = config.igtl->string_commands;
    try {
      igtl = std::make_unique<service::igtl::IgtlBridge>(
          igtl_options, [&log](const std::string& line) { log(line); }, [&server] { server->Wake(); });
    } catch (const std::exception& error) {
      throw std::invalid_argument(std::string("igtl.listen: ") + error.what());
    }
    std::string commands;
    for (const std::string& c : config.igtl->string_commands) commands += (commands.empty() ? "" : ", ") + c;
    log("started: OpenIGTLink (3D Slicer) listening on " + igtl->endpoint() + "; IMAGE downsampled by " +
        std::to_string(config.igtl->image_downsample) +
        "; STRING commands: " + (commands.empty() ? "none" : commands));
  }
  log("started: operator API listening on " + server->endpoint() + "; replay of " +
      std::to_string(replay.files().size()) + " file(s) from " + config.replay->path + " at " +
      std::to_string(config.replay->rate_hz) + " Hz" + (config.replay->once ? ", once" : ", in a loop") +
      "; clock offset: none (replayed files carry no acquisition time)");
  if (config.controller)
    log("controller " + config.controller->endpoint +
        " configured but not driven in replay mode (the live mode drives it: microscope.endpoint); motion "
        "commands are refused");

  std::atomic<int> stop_signal{0};
  std::thread signals = StopSignalThread(&stop_signals, &stop_signal, server.get());
  Mailbox mailbox;
  service::ReplayService loop(
      config.replay->path,
      config.controller ? std::optional<std::string>(config.controller->endpoint) : std::nullopt,
      [&log](const std::string& line) { log(line); });
  std::thread acquisition(Acquisition, &replay, estimator.get(), &mailbox, server.get(), igtl.get(), &log);

  auto publish = [&] {
    const ioct::v1::ServiceState& state = loop.NextState(HostNs(Clock::now()));
    server->PublishState(state);
    if (igtl) igtl->PublishState(state);
  };
  publish();
  auto last_publish = Clock::now();
  const auto period = config.operator_api.state_period;
  std::vector<service::ReceivedCommand> commands;
  std::vector<service::igtl::IgtlCommand> igtl_commands;
  while (stop_signal == 0) {
    commands.clear();
    (void)server->WaitForCommands(std::min<std::chrono::milliseconds>(period, std::chrono::milliseconds(100)),
                                  &commands);
    bool changed = TakeMail(&mailbox, &loop);
    for (const service::ReceivedCommand& command : commands)
      server->Reply(command.client_id, loop.Handle(command.command, command.peer, &changed));
    if (igtl) {
      // 3D Slicer's commands (a Target point, allowed STRING commands) take the operator API's path.
      igtl_commands.clear();
      igtl->TakeCommands(&igtl_commands);
      for (const service::igtl::IgtlCommand& command : igtl_commands)
        igtl->Answer(command, loop.Handle(command.command, command.peer, &changed));
    }
    if (changed || Clock::now() - last_publish >= period) {
      publish();
      last_publish = Clock::now();
    }
  }
  log(std::string("stopping: ") + (stop_signal == SIGTERM ? "SIGTERM" : "SIGINT") + " received");
  replay.RequestStop();
  acquisition.join();
  signals.join();
  igtl.reset();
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
