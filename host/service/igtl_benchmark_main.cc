// ioct-igtl-benchmark: what the 3D Slicer bridge (igtl_bridge.h) delivers to a local OpenIGTLink client
// and what it costs the pose (issue 15, docs/slicer.md "Figures").
//   ioct-igtl-benchmark [--volume FILE] [--seconds S] [--rate-hz R] [--downsample F] [--client-crc]
// Three phases, each printed as figures:
//   1. pose alone: NeedlePoseEstimator (the repository's projection network, classical B-scan classes) on the
//      volume, one estimate after another;
//   2. bridge alone: the volume published at R Hz (default 20) to one local client that reads every byte
//      (and, with --client-crc, checks every CRC-64 as a careful receiver does): volumes/s delivered, MB/s,
//      the publisher's call time, IMAGE latency (complete -> last byte at the client);
//   3. both, as ioct-hostd runs them: each volume published, then estimated, then its pose published; the
//      estimate time against phase 1, and the latency from volume complete to the TRANSFORM at the client.
// Without --volume the volume is the default 1000 x 100 x 1024 size filled with a fixed pattern (no needle:
// the estimate then ends early; give a rendered volume, e.g. from `ioct-sim render`, for the pose figures).

#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "ioct/host/allocator_tuning.h"
#include "ioct/host/service/hostd_config.h"
#include "ioct/host/service/igtl_bridge.h"
#include "ioct/host/service/igtl_crc64.h"
#include "ioct/host/service/igtl_messages.h"
#include "ioct/host/service/replay_service.h"
#include "ioct/host/volume_io.h"
#include "ioct/proto/connection.h"

namespace {

namespace igtl = ioct::host::service::igtl;
using Clock = std::chrono::steady_clock;

std::int64_t UnixNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

double Median(std::vector<double> values) {
  if (values.empty()) return NAN;
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

double Max(const std::vector<double>& values) {
  return values.empty() ? NAN : *std::max_element(values.begin(), values.end());
}

// A local OpenIGTLink client: reads every message whole, optionally checks its CRC, and records for each
// IMAGE and TRANSFORM when its last byte arrived relative to its header timestamp (same machine, same clock).
class Client {
 public:
  Client(const std::string& endpoint, bool check_crc) : check_crc_(check_crc) {
    const auto parsed = ioct::proto::Endpoint::Parse(endpoint).value();
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(parsed.port);
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd_, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0)
      throw std::runtime_error("cannot connect to " + endpoint);
    thread_ = std::thread([this] { Run(); });
  }
  ~Client() {
    stop_ = true;
    thread_.join();
    ::close(fd_);
  }
  struct Figures {
    std::uint64_t images = 0, transforms = 0, bytes = 0, crc_failures = 0;
    std::vector<double> image_latency_ms, transform_latency_ms;
  };
  Figures TakeFigures() {
    const std::lock_guard<std::mutex> lock(mutex_);
    Figures figures = std::move(figures_);
    figures_ = {};
    return figures;
  }

 private:
  bool ReadExactly(std::uint8_t* out, std::size_t bytes) {
    std::size_t got = 0;
    while (got < bytes) {
      pollfd fd{fd_, POLLIN, 0};
      if (::poll(&fd, 1, 100) <= 0) {
        if (stop_) return false;
        continue;
      }
      const ssize_t n = ::recv(fd_, out + got, bytes - got, 0);
      if (n <= 0) return false;
      got += static_cast<std::size_t>(n);
    }
    return true;
  }
  void Run() {
    std::vector<std::uint8_t> body;
    std::array<std::uint8_t, igtl::kHeaderBytes> head{};
    while (!stop_) {
      if (!ReadExactly(head.data(), head.size())) return;
      const igtl::Header header = igtl::UnpackHeader(head);
      body.resize(header.body_bytes);
      if (!ReadExactly(body.data(), body.size())) return;
      const double latency_ms = (UnixNs() - igtl::UnixNsFromTimestamp(header.timestamp)) / 1e6;
      const bool crc_ok = !check_crc_ || igtl::Crc64(body) == header.crc;
      const std::lock_guard<std::mutex> lock(mutex_);
      figures_.bytes += igtl::kHeaderBytes + body.size();
      if (!crc_ok) ++figures_.crc_failures;
      if (header.type == "IMAGE") {
        ++figures_.images;
        figures_.image_latency_ms.push_back(latency_ms);
      } else if (header.type == "TRANSFORM") {
        ++figures_.transforms;
        figures_.transform_latency_ms.push_back(latency_ms);
      }
    }
  }
  int fd_ = -1;
  bool check_crc_;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  Figures figures_;
  std::thread thread_;
};

struct Arguments {
  std::string volume;
  double seconds = 5.0;
  double rate_hz = 20.0;
  int downsample = 1;
  bool client_crc = false;
};

Arguments Parse(int argc, char** argv) {
  Arguments arguments;
  for (int n = 1; n < argc; ++n) {
    const std::string flag = argv[n];
    auto value = [&]() -> std::string {
      if (n + 1 >= argc) throw std::invalid_argument(flag + " needs a value");
      return argv[++n];
    };
    if (flag == "--volume") {
      arguments.volume = value();
    } else if (flag == "--seconds") {
      arguments.seconds = std::stod(value());
    } else if (flag == "--rate-hz") {
      arguments.rate_hz = std::stod(value());
    } else if (flag == "--downsample") {
      arguments.downsample = std::stoi(value());
    } else if (flag == "--client-crc") {
      arguments.client_crc = true;
    } else {
      throw std::invalid_argument("unknown argument '" + flag +
                                  "'; usage: ioct-igtl-benchmark [--volume FILE] [--seconds S] [--rate-hz R] "
                                  "[--downsample F] [--client-crc]");
    }
  }
  if (!(arguments.seconds > 0.0 && arguments.seconds <= 600.0))
    throw std::invalid_argument("--seconds: accepted (0, 600]");
  if (!(arguments.rate_hz > 0.0 && arguments.rate_hz <= 1000.0))
    throw std::invalid_argument("--rate-hz: accepted (0, 1000]");
  return arguments;
}

std::shared_ptr<const ioct::host::Volume> LoadVolume(const std::string& path) {
  auto volume = std::make_shared<ioct::host::Volume>();
  if (path.empty()) {
    volume->Reset(ioct::host::VolumeGeometry{}, ioct::host::SampleType::kUint8);
    auto samples = volume->u8();
    for (std::size_t n = 0; n < samples.size(); ++n)
      samples[n] = static_cast<std::uint8_t>((n * 2654435761u) >> 24);
    return volume;
  }
  const auto status = ioct::host::ReadVolumeFile(path, ioct::host::VolumeReadOptions{}, volume.get());
  if (!status.ok()) throw std::invalid_argument("--volume " + path + ": " + status.message());
  return volume;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    (void)ioct::host::TuneAllocatorForLargeBuffers();
    const Arguments arguments = Parse(argc, argv);
    const auto volume = LoadVolume(arguments.volume);
    const auto& g = volume->geometry();
    const double volume_mb = volume->bytes().size() / 1e6;
    std::printf("volume: %d x %d x %d, %.1f MB (%s); IMAGE downsampled by %d; client CRC check: %s\n",
                g.ascan_count, g.bscan_count, g.samples_per_ascan, volume_mb,
                arguments.volume.empty() ? "synthetic, no needle" : arguments.volume.c_str(),
                arguments.downsample, arguments.client_crc ? "on" : "off");
    ioct::host::service::ModelsConfig models =
        ioct::host::service::ParseHostdConfig({{"models", {{"bscan_model", "classical"}}}}, "").models;
    auto estimator = models.MakePoseEstimator();
    ioct::host::NeedlePose pose;

    // 1. The pose alone.
    std::vector<double> alone_ms;
    const auto alone_end = Clock::now() + std::chrono::duration<double>(arguments.seconds);
    while (Clock::now() < alone_end || alone_ms.size() < 3) {
      const auto start = Clock::now();
      estimator->Estimate(*volume, nullptr, &pose);
      alone_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
    }
    std::printf("1. pose alone: %zu estimates, median %.1f ms, max %.1f ms (pose %s)\n", alone_ms.size(),
                Median(alone_ms), Max(alone_ms), ioct::host::PoseCodeName(pose.code));

    igtl::IgtlBridgeOptions options;
    options.server.endpoint = "tcp:127.0.0.1:0";
    options.image_downsample = arguments.downsample;
    igtl::IgtlBridge bridge(options,
                            [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); }, {});
    Client client(bridge.endpoint(), arguments.client_crc);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));

    // 2. The bridge alone.
    std::vector<double> publish_us;
    std::uint64_t published = 0;
    (void)client.TakeFigures();
    const auto period = std::chrono::duration<double>(1.0 / arguments.rate_hz);
    const auto start2 = Clock::now();
    for (auto next = start2; Clock::now() - start2 < std::chrono::duration<double>(arguments.seconds);) {
      std::this_thread::sleep_until(next);
      next += std::chrono::duration_cast<Clock::duration>(period);
      const auto call = Clock::now();
      bridge.PublishVolume(volume, ++published, UnixNs());
      publish_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - call).count());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the last IMAGE on its way
    const double seconds2 = std::chrono::duration<double>(Clock::now() - start2).count() - 0.5;
    auto figures = client.TakeFigures();
    std::printf(
        "2. bridge alone: %llu volumes published at %.0f Hz, %llu IMAGEs received (%.1f volumes/s, %.0f "
        "MB/s), %llu "
        "coalesced; publish call median %.1f us, max %.1f us; IMAGE complete -> received median %.1f ms, max "
        "%.1f "
        "ms; CRC failures %llu; clients dropped %llu\n",
        static_cast<unsigned long long>(published), arguments.rate_hz,
        static_cast<unsigned long long>(figures.images), figures.images / seconds2,
        figures.bytes / 1e6 / seconds2,
        static_cast<unsigned long long>(bridge.volumes_skipped() + bridge.server().images_coalesced()),
        Median(publish_us), Max(publish_us), Median(figures.image_latency_ms), Max(figures.image_latency_ms),
        static_cast<unsigned long long>(figures.crc_failures),
        static_cast<unsigned long long>(bridge.server().clients_dropped()));

    // 3. Both, as ioct-hostd's acquisition thread and service loop run them.
    std::vector<double> with_ms;
    const std::uint64_t skipped_before = bridge.volumes_skipped() + bridge.server().images_coalesced();
    const auto start3 = Clock::now();
    while (Clock::now() - start3 < std::chrono::duration<double>(arguments.seconds) || with_ms.size() < 3) {
      const std::uint64_t id = ++published;
      bridge.PublishVolume(volume, id, UnixNs());
      const auto start = Clock::now();
      estimator->Estimate(*volume, nullptr, &pose);
      with_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
      ioct::v1::ServiceState state;
      state.set_workflow_state("wait_for_target");
      *state.mutable_pose() = ioct::host::service::PoseMessage(pose, id, with_ms.back());
      if (!pose.ok()) {  // a needle-less volume: a pose at the centre, so that a TRANSFORM goes out
        state.mutable_pose()->set_code("ok");
        state.mutable_pose()->mutable_tip_v_um()->set_x_um(1250.0);
      }
      bridge.PublishState(state);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    const double seconds3 = std::chrono::duration<double>(Clock::now() - start3).count() - 0.5;
    figures = client.TakeFigures();
    std::printf(
        "3. both: %zu volumes; estimate median %.1f ms, max %.1f ms (alone %.1f ms: %+.1f %%); %llu IMAGEs "
        "(%.1f "
        "volumes/s), %llu coalesced; volume complete -> TRANSFORM received median %.1f ms, max %.1f ms; "
        "IMAGE "
        "median %.1f ms; CRC failures %llu\n",
        with_ms.size(), Median(with_ms), Max(with_ms), Median(alone_ms),
        100.0 * (Median(with_ms) / Median(alone_ms) - 1.0), static_cast<unsigned long long>(figures.images),
        figures.images / seconds3,
        static_cast<unsigned long long>(bridge.volumes_skipped() + bridge.server().images_coalesced() -
                                        skipped_before),
        Median(figures.transform_latency_ms), Max(figures.transform_latency_ms),
        Median(figures.image_latency_ms), static_cast<unsigned long long>(figures.crc_failures));
    const bool ok =
        figures.crc_failures == 0 && bridge.server().clients_dropped() == 0 && figures.transforms > 0;
    return ok ? 0 : 1;
  } catch (const std::exception& error) {
    std::cerr << "ioct-igtl-benchmark: " << error.what() << "\n";
    return 2;
  }
}
