// ioct-can-monitor: prints and decodes CANopen traffic (NMT, SYNC, PDO, SDO, EMCY, heartbeat, error
// frames) on a bus, with a summary (frames per function, frame rate, estimated bus load at the given
// bit rate) at the end. Read-only: it never sends.
#include <chrono>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include "cli.h"
#include "frame_decoder.h"
#include "ioct/drivers/canopen.h"
#include "ioct/hal/can_endpoint.h"

namespace {

volatile std::sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

constexpr const char* kUsage = R"(usage: ioct-can-monitor --can ENDPOINT [options]
Prints every CANopen frame on the bus, decoded, until Ctrl-C (or --duration-s / --count).
  --can ENDPOINT          socketcan:IFACE | udp_multicast:GROUP:PORT (required)
  --nodes LIST            only frames of these node ids (comma-separated; NMT and SYNC always shown)
  --duration-s S          stop after S seconds
  --count N               stop after N frames
  --bitrate-bit-per-s B   for the bus-load estimate (default 1000000)
  --quiet                 print only the summary
  --raw                   also print the raw id and bytes
Example: ioct-can-monitor --can socketcan:can0 --nodes 1,2,3 --duration-s 10
)";

// Classic CAN frame length in bits with worst-case stuffing (11-bit id): 47 + 8 n + floor((34 + 8 n - 1) /
// 4).
double FrameBits(int dlc) { return 47.0 + 8.0 * dlc + (34.0 + 8.0 * dlc - 1.0) / 4.0; }

}  // namespace

int main(int argc, char** argv) {
  ioct::tools::CommandLine cli(argc, argv, kUsage, {"--quiet", "--raw"});
  std::set<int> nodes;
  if (cli.Has("--nodes")) {
    std::stringstream list(cli.Get("--nodes"));
    for (std::string part; std::getline(list, part, ',');)
      nodes.insert(static_cast<int>(cli.ParseInteger("--nodes", part, 1, 127)));
  }
  const double duration_s = cli.Number("--duration-s", 0, 0, 1e7);
  const double count = static_cast<double>(cli.Integer("--count", 0, 0, 1'000'000'000'000));
  const double bitrate = cli.Number("--bitrate-bit-per-s", 1e6, 1e4, 1e6);
  std::unique_ptr<ioct::hal::CanBus> bus;
  try {
    bus = ioct::hal::OpenCanBus(ioct::hal::ParseCanEndpoint(cli.Require("--can")));
  } catch (const std::invalid_argument& error) {
    cli.Fail(error.what());
  } catch (const std::exception& error) {
    std::cerr << "ioct-can-monitor: " << error.what() << std::endl;
    return 1;
  }
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  const bool quiet = cli.Has("--quiet");
  const bool raw = cli.Has("--raw");
  std::cerr << "ioct-can-monitor: listening on " << bus->Name() << " (Ctrl-C to stop)" << std::endl;
  const auto start = std::chrono::steady_clock::now();
  std::map<std::string, std::uint64_t> per_function;
  std::uint64_t frames = 0;
  double bits = 0;
  while (!g_stop) {
    const auto now = std::chrono::steady_clock::now();
    if (duration_s > 0 && now - start > std::chrono::duration<double>(duration_s)) break;
    if (count > 0 && frames >= count) break;
    ioct::hal::CanFrame frame;
    const ioct::hal::HalStatus status = bus->Receive(frame, std::chrono::milliseconds(100));
    if (status.code() == ioct::hal::HalCode::kTimeout) continue;
    if (!status.ok()) {
      std::cerr << "receive: " << status.ToString() << std::endl;
      continue;
    }
    const ioct::drivers::CobIdInfo info = ioct::drivers::ClassifyCobId(frame.id);
    if (!nodes.empty() && info.node_id != 0 && !nodes.count(info.node_id) && !frame.error) continue;
    ++frames;
    bits += FrameBits(frame.dlc);
    ++per_function[frame.error ? "error" : ioct::drivers::CobFunctionName(info.function)];
    if (quiet) continue;
    const double t = std::chrono::duration<double>(frame.timestamp - start).count();
    std::printf("%10.4f  %s%s%s\n", t, raw ? ioct::tools::RawFrame(frame).c_str() : "", raw ? "  " : "",
                ioct::tools::DescribeCanopenFrame(frame).c_str());
    std::fflush(stdout);
  }
  const double elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("summary: %llu frames in %.2f s (%.0f frames/s), bus load %.1f %% at %.0f bit/s; bus %s\n",
              static_cast<unsigned long long>(frames), elapsed_s, frames / std::max(elapsed_s, 1e-9),
              100.0 * bits / std::max(elapsed_s, 1e-9) / bitrate, bitrate,
              ioct::hal::CanBusStateName(bus->State()));
  for (const auto& [function, n] : per_function) {
    std::printf("  %-13s %llu\n", function.c_str(), static_cast<unsigned long long>(n));
  }
  return 0;
}
