#include "ioct/host/service/volume_replay.h"

#include <doctest/doctest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "ioct/host/nrrd_io.h"

namespace ioct::host::service {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// A fresh directory under the temp directory, removed at the end of the test.
struct TempDirectory {
  explicit TempDirectory(const std::string& name) : path(fs::temp_directory_path() / name) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDirectory() { fs::remove_all(path); }
  std::string File(const std::string& name) const { return (path / name).string(); }
  fs::path path;
};

// Writes a small volume whose first sample is `marker`, so that the test can tell the files apart.
void WriteMarkedVolume(const std::string& path, std::uint8_t marker) {
  VolumeGeometry g;
  g.ascan_count = 4;
  g.bscan_count = 3;
  g.samples_per_ascan = 5;
  Volume volume(g, SampleType::kUint8);
  volume.u8()[0] = marker;
  REQUIRE(WriteNrrd(path, volume).ok());
}

VolumeReplayOptions Fast(const std::string& path, bool once) {
  VolumeReplayOptions options;
  options.path = path;
  options.rate_hz = 1000.0;
  options.once = once;
  return options;
}

TEST_CASE("VolumeReplay plays the files of a directory in name order, once, then says it finished") {
  TempDirectory dir("ioct_replay_order");
  WriteMarkedVolume(dir.File("b.nrrd"), 2);
  WriteMarkedVolume(dir.File("a.nrrd"), 1);
  WriteMarkedVolume(dir.File("c.nrrd"), 3);
  std::ofstream(dir.File("notes.txt")) << "not a volume";  // ignored: not a volume extension
  VolumeReplay replay(Fast(dir.path.string(), true));
  REQUIRE(replay.files().size() == 3);
  Volume volume;
  std::string why;
  for (std::uint8_t marker = 1; marker <= 3; ++marker) {
    REQUIRE(replay.Acquire(&volume, nullptr, &why));
    CHECK(volume.u8()[0] == marker);
    CHECK(replay.last().volume_id == marker);
    CHECK(replay.last().pass == 0);
    CHECK_FALSE(replay.last().has_acquisition_time);
  }
  CHECK(replay.last().file == dir.File("c.nrrd"));
  CHECK_FALSE(replay.Acquire(&volume, nullptr, &why));
  CHECK(why == "replay finished: 3 of 3 files played once");
  CHECK(replay.finished());
  CHECK_FALSE(replay.Acquire(&volume, nullptr, &why));  // and stays so
}

TEST_CASE("VolumeReplay loops over the files with increasing volume ids and passes") {
  TempDirectory dir("ioct_replay_loop");
  WriteMarkedVolume(dir.File("1.nrrd"), 10);
  WriteMarkedVolume(dir.File("2.nrrd"), 20);
  VolumeReplay replay(Fast(dir.path.string(), false));
  Volume volume;
  std::string why;
  std::vector<int> markers;
  for (int n = 0; n < 5; ++n) {
    REQUIRE(replay.Acquire(&volume, nullptr, &why));
    markers.push_back(volume.u8()[0]);
    CHECK(replay.last().volume_id == static_cast<std::uint64_t>(n + 1));
    CHECK(replay.last().pass == n / 2);
  }
  CHECK(markers == std::vector<int>{10, 20, 10, 20, 10});
  CHECK_FALSE(replay.finished());
}

TEST_CASE(
    "VolumeReplay reports and skips an unreadable file in a directory, and ends when none can be read") {
  TempDirectory dir("ioct_replay_bad");
  WriteMarkedVolume(dir.File("a.nrrd"), 1);
  std::ofstream(dir.File("b.nrrd")) << "garbage";
  WriteMarkedVolume(dir.File("c.nrrd"), 3);
  std::vector<std::string> logged;
  VolumeReplay replay(Fast(dir.path.string(), true),
                      [&](const std::string& line) { logged.push_back(line); });
  Volume volume;
  std::string why;
  REQUIRE(replay.Acquire(&volume, nullptr, &why));
  CHECK(volume.u8()[0] == 1);
  REQUIRE(replay.Acquire(&volume, nullptr, &why));  // b skipped inside this call
  CHECK(volume.u8()[0] == 3);
  CHECK(replay.last().volume_id == 2);
  REQUIRE(replay.skipped().size() == 1);
  CHECK(replay.skipped()[0].file == dir.File("b.nrrd"));
  CHECK(replay.skipped()[0].Describe().find("b.nrrd") != std::string::npos);
  CHECK(replay.skipped()[0].reason.find("magic") != std::string::npos);  // the NRRD reader's own reason
  REQUIRE(logged.size() == 1);
  CHECK(logged[0].find("b.nrrd") != std::string::npos);
  CHECK_FALSE(replay.Acquire(&volume, nullptr, &why));
  CHECK(why == "replay finished: 2 of 3 files played once");

  TempDirectory broken("ioct_replay_all_bad");
  std::ofstream(broken.File("x.nrrd")) << "garbage";
  std::ofstream(broken.File("y.npz")) << "garbage";
  VolumeReplay none(Fast(broken.path.string(), false));  // looping, yet it must not spin
  CHECK_FALSE(none.Acquire(&volume, nullptr, &why));
  CHECK(why.find("none of the 2 files") != std::string::npos);
  CHECK(none.skipped().size() == 2);
  CHECK(none.finished());
}

TEST_CASE("VolumeReplay refuses a missing path, an empty directory and a file of another format") {
  TempDirectory dir("ioct_replay_refuse");
  CHECK_THROWS_WITH_AS(VolumeReplay(Fast(dir.File("missing"), true)),
                       doctest::Contains("missing: does not exist"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(
      VolumeReplay(Fast(dir.path.string(), true)),
      doctest::Contains("directory holds no volume files; accepted: .nrrd, .nhdr, .npz, .vol"),
      std::invalid_argument);
  std::ofstream(dir.File("scan.tif")) << "x";
  CHECK_THROWS_WITH_AS(VolumeReplay(Fast(dir.File("scan.tif"), true)), doctest::Contains("not a volume file"),
                       std::invalid_argument);
  VolumeReplayOptions options = Fast(dir.path.string(), true);
  options.rate_hz = 0.0;
  CHECK_THROWS_WITH_AS(VolumeReplay{options}, doctest::Contains("rate_hz = 0; expected (0, 1000]"),
                       std::invalid_argument);
}

TEST_CASE("VolumeReplay serves one file at the configured rate") {
  TempDirectory dir("ioct_replay_rate");
  WriteMarkedVolume(dir.File("only.nrrd"), 7);
  VolumeReplayOptions options = Fast(dir.File("only.nrrd"), false);
  options.rate_hz = 50.0;  // 20 ms apart
  VolumeReplay replay(options);
  Volume volume;
  std::string why;
  const auto start = Clock::now();
  for (int n = 0; n < 6; ++n) REQUIRE(replay.Acquire(&volume, nullptr, &why));
  const double elapsed_ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  // The first at once, then five periods of 20 ms.
  CHECK(elapsed_ms >= 99.0);
  CHECK(elapsed_ms < 1000.0);
  CHECK(replay.last().volume_id == 6);
  CHECK(replay.last().pass == 5);
}

TEST_CASE("VolumeReplay::RequestStop ends a waiting Acquire at once") {
  TempDirectory dir("ioct_replay_stop");
  WriteMarkedVolume(dir.File("only.nrrd"), 7);
  VolumeReplayOptions options = Fast(dir.File("only.nrrd"), false);
  options.rate_hz = 0.1;  // the second volume is due 10 s after the first
  VolumeReplay replay(options);
  Volume volume;
  std::string why;
  REQUIRE(replay.Acquire(&volume, nullptr, &why));
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    replay.RequestStop();
  });
  const auto start = Clock::now();
  CHECK_FALSE(replay.Acquire(&volume, nullptr, &why));
  const double waited_s = std::chrono::duration<double>(Clock::now() - start).count();
  stopper.join();
  CHECK(why == "replay stopped");
  CHECK(waited_s < 2.0);
}

}  // namespace
}  // namespace ioct::host::service
