// ioct-sim: the iOCT microscope simulator's command line (issue 3, docs/simulator.md).
//   ioct-sim render  --scene air|tissue --seed N [--lost-bscans F] [--config FILE] [--gzip] [--uint16]
//                    [--threads T] --out DIR
//   ioct-sim stream  --endpoint tcp:HOST:PORT --scene air|tissue --seed N [--volumes K] [--rate-hz R]
//                    [--drop-bscans F] [--lost-bscans F] [--config FILE]
//   ioct-sim microscope --endpoint tcp:HOST:PORT --scene-file F --mount-file F --truth-file F
//                    [--rate-hz R] [--threads T] [--volumes K] [--idle-ms N]
//   ioct-sim dataset --out DIR --count N --seed S [--scenes air,tissue] [--threads T]
// Exit status: 0 ok, 1 runtime failure (I/O, network), 2 bad command line or configuration.

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>
#include <string>

#include "ioct/hal/command_line.h"
#include "ioct/sim/bscan_streamer.h"
#include "ioct/sim/dataset.h"
#include "ioct/sim/ground_truth_io.h"
#include "ioct/sim/renderer.h"
#include "ioct/sim/robot_microscope.h"
#include "ioct/sim/scene_json.h"
#include "ioct/sim/scene_parameters.h"

namespace {

using ioct::sim::SceneKind;
using ioct::sim::SceneParameters;

constexpr const char* kUsage =
    "usage:\n"
    "  ioct-sim render  --scene air|tissue --seed N [--lost-bscans F] [--config FILE] [--gzip] [--uint16]\n"
    "                   [--threads T] --out DIR\n"
    "  ioct-sim stream  --endpoint tcp:HOST:PORT|unix:PATH --scene air|tissue --seed N [--volumes K]\n"
    "                   [--rate-hz R] [--drop-bscans F] [--lost-bscans F] [--config FILE] [--threads T]\n"
    "  ioct-sim microscope --endpoint tcp:HOST:PORT|unix:PATH --scene-file SCENE.json --mount-file "
    "MOUNT.json\n"
    "                   --truth-file TRUTH.json [--rate-hz R] [--threads T] [--volumes K] [--idle-ms N]\n"
    "                   images the needle where ioct-drive-sim's truth file says the robot is, until "
    "SIGTERM\n"
    "  ioct-sim dataset --out DIR --count N --seed S [--scenes air,tissue] [--threads T]\n";

// A command-line mistake: exit 2 with the usage.
struct UsageError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

class Arguments {
 public:
  Arguments(int argc, char** argv, const std::set<std::string>& flags,
            const std::set<std::string>& switches) {
    for (int n = 2; n < argc; ++n) {
      const std::string arg = argv[n];
      if (switches.count(arg)) {
        values_.insert_or_assign(arg, std::string(1, '1'));
      } else if (flags.count(arg)) {
        if (n + 1 >= argc) throw UsageError(std::string(arg).append(" needs a value"));
        values_[arg] = argv[++n];
      } else {
        throw UsageError(std::string("unknown argument '").append(arg).append("'"));
      }
    }
  }
  bool Has(const std::string& flag) const { return values_.count(flag) != 0; }
  std::string Text(const std::string& flag) const {
    auto it = values_.find(flag);
    if (it == values_.end()) throw UsageError(flag + " is required");
    return it->second;
  }
  double Number(const std::string& flag, double low, double high) const {
    return ioct::hal::ParseNumber(flag, Text(flag), low, high);
  }
  int Integer(const std::string& flag, int low, int high) const {
    return ioct::hal::ParseInt(flag, Text(flag), low, high);
  }
  std::uint64_t Seed(const std::string& flag) const { return ioct::hal::ParseUnsigned(flag, Text(flag)); }

 private:
  std::map<std::string, std::string> values_;
};

SceneParameters SceneFromArguments(const Arguments& args) {
  SceneParameters scene =
      ioct::sim::RandomScene(ioct::sim::ParseSceneKind(args.Text("--scene")), args.Seed("--seed"));
  if (args.Has("--lost-bscans")) scene.imaging.lost_bscan_fraction = args.Number("--lost-bscans", 0.0, 0.9);
  if (args.Has("--uint16")) scene.imaging.sample_type = ioct::host::SampleType::kUint16;
  if (args.Has("--config")) {
    const std::string path = args.Text("--config");
    std::ifstream in(path);
    if (!in) throw std::invalid_argument("--config " + path + ": cannot open");
    nlohmann::json config;
    try {
      config = nlohmann::json::parse(in);
    } catch (const nlohmann::json::exception& error) {
      throw std::invalid_argument("--config " + path + ": " + error.what());
    }
    ioct::sim::ApplySceneJson(config, &scene);
  }
  return scene;
}

int Render(int argc, char** argv) {
  const Arguments args(argc, argv, {"--scene", "--seed", "--lost-bscans", "--config", "--out", "--threads"},
                       {"--gzip", "--uint16"});
  const SceneParameters scene = SceneFromArguments(args);
  const std::string out = args.Text("--out");
  ioct::sim::RenderOptions options;
  if (args.Has("--threads")) options.threads = args.Integer("--threads", 1, 64);
  ioct::host::Volume volume;
  ioct::sim::GroundTruth truth;
  ioct::sim::RenderVolume(scene, &volume, &truth, options);
  const auto write_start = std::chrono::steady_clock::now();
  const ioct::sim::WriteStatus status = ioct::sim::WriteRenderOutput(
      out, volume, truth,
      args.Has("--gzip") ? ioct::host::NrrdEncoding::kGzip : ioct::host::NrrdEncoding::kRaw);
  if (!status.ok) {
    std::fprintf(stderr, "ioct-sim render: %s\n", status.message.c_str());
    return 1;
  }
  const double write_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - write_start).count();
  std::printf(
      "ioct-sim render: %s seed %llu -> %s: render %.3f s, write %.3f s; tip_voxel [%.2f, %.2f, %.2f], "
      "theta_z %.4f rad, theta_y %.4f rad, %s, %zu lost B-scans\n",
      ioct::sim::SceneKindName(scene.kind), static_cast<unsigned long long>(scene.seed), out.c_str(),
      truth.render_seconds, write_s, truth.tip_voxel.i, truth.tip_voxel.j, truth.tip_voxel.k,
      truth.theta_z_rad, truth.theta_y_rad, truth.contact_state.c_str(), truth.lost_bscans.size());
  return 0;
}

int Stream(int argc, char** argv) {
  const Arguments args(argc, argv,
                       {"--endpoint", "--scene", "--seed", "--volumes", "--rate-hz", "--drop-bscans",
                        "--lost-bscans", "--config", "--threads"},
                       {"--uint16"});
  const SceneParameters scene = SceneFromArguments(args);
  ioct::sim::StreamOptions options;
  options.endpoint = args.Text("--endpoint");
  if (args.Has("--volumes")) options.volume_count = args.Integer("--volumes", 1, 1000000);
  if (args.Has("--rate-hz")) options.rate_hz = args.Number("--rate-hz", 1e-3, 1000.0);
  if (args.Has("--drop-bscans")) options.drop_bscan_fraction = args.Number("--drop-bscans", 0.0, 0.9);
  if (args.Has("--threads")) options.render_threads = args.Integer("--threads", 1, 64);
  ioct::sim::StreamSummary summary;
  const ioct::proto::LinkStatus status = ioct::sim::StreamVolumes(scene, options, &summary);
  std::size_t dropped = 0;
  for (const auto& list : summary.dropped_bscans) dropped += list.size();
  std::printf("ioct-sim stream: %d volumes, %d B-scans sent, %zu dropped, %.3f s to %s\n",
              summary.volumes_sent, summary.bscans_sent, dropped, summary.seconds, options.endpoint.c_str());
  if (!status.ok()) {
    std::fprintf(stderr, "ioct-sim stream: %s\n", status.ToString().c_str());
    return 1;
  }
  return 0;
}

std::atomic<bool> g_stop{false};
void OnStopSignal(int) { g_stop.store(true); }

nlohmann::json ReadJsonFile(const std::string& flag, const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument(flag + " " + path + ": cannot open");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& error) {
    throw std::invalid_argument(flag + " " + path + ": " + error.what());
  }
}

int Microscope(int argc, char** argv) {
  const Arguments args(argc, argv,
                       {"--endpoint", "--scene-file", "--mount-file", "--truth-file", "--rate-hz",
                        "--threads", "--volumes", "--idle-ms"},
                       {});
  SceneParameters scene;
  ioct::sim::ApplySceneJson(ReadJsonFile("--scene-file", args.Text("--scene-file")), &scene);
  const ioct::sim::NeedleMount mount =
      ioct::sim::NeedleMountFromJson(ReadJsonFile("--mount-file", args.Text("--mount-file")));
  ioct::sim::RobotMicroscopeOptions options;
  options.stream.endpoint = args.Text("--endpoint");
  options.stream.volume_count = 1000000;
  options.stream.rate_hz = 20.0;
  options.truth_file = args.Text("--truth-file");
  if (args.Has("--rate-hz")) options.stream.rate_hz = args.Number("--rate-hz", 1e-3, 1000.0);
  if (args.Has("--threads"))
    options.stream.render_threads = args.Integer("--threads", 1, 64);
  if (args.Has("--volumes")) options.stream.volume_count = args.Integer("--volumes", 1, 1000000);
  if (args.Has("--idle-ms")) {
    options.idle_period = std::chrono::milliseconds(args.Integer("--idle-ms", 1, 600000));
  }
  std::signal(SIGTERM, OnStopSignal);
  std::signal(SIGINT, OnStopSignal);
  std::printf("ioct-sim microscope: %s scene, seed %llu, streaming to %s\n",
              ioct::sim::SceneKindName(scene.kind), static_cast<unsigned long long>(scene.seed),
              options.stream.endpoint.c_str());
  std::fflush(stdout);
  ioct::sim::StreamSummary summary;
  const ioct::proto::LinkStatus status =
      ioct::sim::RunRobotMicroscope(scene, mount, options, g_stop, &summary);
  std::printf("ioct-sim microscope: %d volumes, %d B-scans sent in %.1f s\n", summary.volumes_sent,
              summary.bscans_sent, summary.seconds);
  if (!status.ok()) {
    std::fprintf(stderr, "ioct-sim microscope: %s\n", status.ToString().c_str());
    return 1;
  }
  return 0;
}

int Dataset(int argc, char** argv) {
  const Arguments args(argc, argv, {"--out", "--count", "--seed", "--scenes", "--threads"}, {});
  ioct::sim::DatasetOptions options;
  options.directory = args.Text("--out");
  options.count = args.Integer("--count", 1, 1000000);
  options.seed = args.Seed("--seed");
  if (args.Has("--threads")) options.render_threads = args.Integer("--threads", 1, 64);
  if (args.Has("--scenes")) {
    options.scenes.clear();
    std::stringstream list(args.Text("--scenes"));
    std::string name;
    while (std::getline(list, name, ',')) options.scenes.push_back(ioct::sim::ParseSceneKind(name));
  }
  const ioct::sim::DatasetSummary summary = ioct::sim::ExportDataset(options, [](int done, int count) {
    std::fprintf(stderr, "\rioct-sim dataset: %d / %d samples", done, count);
    if (done == count) std::fprintf(stderr, "\n");
  });
  if (!summary.error.empty()) {
    std::fprintf(stderr, "\nioct-sim dataset: %s\n", summary.error.c_str());
    return 1;
  }
  std::printf("ioct-sim dataset: %d samples in %.1f s -> %s\n", summary.samples, summary.seconds,
              options.directory.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "help") {
    std::fputs(kUsage, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string command = argv[1];
  try {
    if (command == "render") return Render(argc, argv);
    if (command == "stream") return Stream(argc, argv);
    if (command == "dataset") return Dataset(argc, argv);
    if (command == "microscope") return Microscope(argc, argv);
    throw UsageError("unknown command '" + command + "'");
  } catch (const UsageError& error) {
    std::fprintf(stderr, "ioct-sim: %s\n%s", error.what(), kUsage);
    return 2;
  } catch (const ioct::hal::CommandLineError& error) {  // a refused flag value
    std::fprintf(stderr, "ioct-sim: %s\n%s", error.what(), kUsage);
    return 2;
  } catch (const std::invalid_argument& error) {
    std::fprintf(stderr, "ioct-sim: %s\n", error.what());
    return 2;
  } catch (const std::exception& error) {
    std::fprintf(stderr, "ioct-sim: %s\n", error.what());
    return 1;
  }
}
