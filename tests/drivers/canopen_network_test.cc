#include "ioct/drivers/canopen_network.h"

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <stdexcept>

#include "allocation_guard.h"
#include "simulated_network.h"

using namespace ioct;
using namespace ioct::drivers;
using namespace std::chrono_literals;
using hal::CanFrame;

namespace {

Cia402DriveConfig Config(std::uint8_t node) {
  Cia402DriveConfig config;
  config.node_id = node;
  config.scaling.counts_per_um = 10.0;
  config.tpdo_timeout = 5ms;
  return config;
}

// A CanBus with fixed rings and no heap: for the allocation guard around the cyclic path.
class StaticBus final : public hal::CanBus {
 public:
  hal::HalStatus Send(const CanFrame& frame) override {
    sent_[sent_count_++ % sent_.size()] = frame;
    return hal::HalStatus::Ok();
  }
  hal::HalStatus Receive(CanFrame& frame, std::chrono::microseconds) override {
    if (read_ == write_) return hal::HalStatus(hal::HalCode::kTimeout, "empty");
    frame = inbound_[read_++ % inbound_.size()];
    return hal::HalStatus::Ok();
  }
  hal::HalStatus SetFilters(std::span<const hal::CanFilter>) override { return hal::HalStatus::Ok(); }
  hal::CanBusState State() const override { return hal::CanBusState::kErrorActive; }
  std::string_view Name() const override { return "static"; }
  void Inject(const CanFrame& frame) { inbound_[write_++ % inbound_.size()] = frame; }
  std::size_t sent_count() const { return sent_count_; }

 private:
  std::array<CanFrame, 256> inbound_{};
  std::array<CanFrame, 256> sent_{};
  std::size_t read_ = 0;
  std::size_t write_ = 0;
  std::size_t sent_count_ = 0;
};

}  // namespace

TEST_CASE("CanopenNetwork refuses duplicate node ids and more than eight drives") {
  hal::MockCanBus bus;
  CanopenNetwork network(bus);
  std::vector<std::unique_ptr<Cia402Drive>> drives;
  for (std::uint8_t node = 1; node <= 9; ++node)
    drives.push_back(std::make_unique<Cia402Drive>(Config(node)));
  Cia402Drive duplicate(Config(1));
  network.AddDrive(*drives[0]);
  CHECK_THROWS_AS(network.AddDrive(duplicate), std::invalid_argument);
  for (int i = 1; i < 8; ++i) network.AddDrive(*drives[i]);
  CHECK_THROWS_AS(network.AddDrive(*drives[8]), std::invalid_argument);
  CHECK(network.FindDrive(8) == drives[7].get());
  CHECK(network.FindDrive(9) == nullptr);
}

TEST_CASE("CanopenNetwork dispatches frames by COB-ID and bounds the frames per poll") {
  hal::MockCanBus bus;
  CanopenNetworkOptions options;
  options.max_frames_per_poll = 3;
  CanopenNetwork network(bus, options);
  Cia402Drive a(Config(1));
  Cia402Drive b(Config(2));
  network.AddDrive(a);
  network.AddDrive(b);
  CanFrame tpdo;
  tpdo.dlc = 6;
  tpdo.id = cob::kTpdo1 + 2;
  WriteU32(&tpdo.data[2], 77);
  bus.Inject(tpdo);
  CanFrame foreign;
  foreign.id = cob::kTpdo1 + 5;
  bus.Inject(foreign);
  bus.Inject(foreign);
  bus.Inject(foreign);
  const PollSummary summary = network.Poll(hal::TimePoint{} + 1s);
  CHECK(summary.frames == 3);
  CHECK(summary.unknown_frames == 2);
  CHECK(summary.budget_exhausted);
  CHECK(b.position_actual_counts() == 77);
  CHECK(a.tpdo_count() == 0);
  CHECK(bus.pending() == 1);
}

TEST_CASE("CanopenNetwork sends one RPDO per drive, then SYNC") {
  hal::MockCanBus bus;
  CanopenNetwork network(bus);
  Cia402Drive a(Config(1));
  Cia402Drive b(Config(2));
  network.AddDrive(a);
  network.AddDrive(b);
  REQUIRE(network.SendRpdos().ok());
  REQUIRE(network.SendSync().ok());
  REQUIRE(bus.sent().size() == 3);
  CHECK(bus.sent()[0].id == 0x201);
  CHECK(bus.sent()[1].id == 0x202);
  CHECK(bus.sent()[2].id == 0x080);
  bus.SetState(hal::CanBusState::kBusOff);
  CHECK(network.SendSync().code() == DriverCode::kBus);
  CHECK(network.AnyFault());
}

TEST_CASE("CanopenNetwork configures, enables and moves three simulated drives in CSP") {
  testing::SimulatedNetwork sim({1, 2, 3});
  CanopenNetwork network(sim.bus());
  std::vector<std::unique_ptr<Cia402Drive>> drives;
  for (std::uint8_t node = 1; node <= 3; ++node) {
    drives.push_back(std::make_unique<Cia402Drive>(Config(node)));
    network.AddDrive(*drives.back());
  }
  REQUIRE(network.ConfigureDrives(sim).ok());
  REQUIRE(network.StartDrives(sim.Now()).ok());
  for (auto& drive : drives) drive->RequestPower(PowerTarget::kEnabled);
  const double targets_um[] = {150.0, -80.0, 42.3};
  for (int tick = 0; tick < 600; ++tick) {  // 1 kHz for 0.6 s
    (void)network.Poll(sim.Now());
    for (std::size_t j = 0; j < drives.size(); ++j) {
      if (drives[j]->operation_enabled()) {
        // a ramp at 500 um/s towards the target
        const double current = drives[j]->target_um();
        const double step = std::clamp(targets_um[j] - current, -0.5, 0.5);
        REQUIRE(drives[j]->WriteTarget(current + step).ok());
      }
    }
    REQUIRE(network.SendRpdos().ok());
    REQUIRE(network.SendSync().ok());
    sim.Advance(1ms);
  }
  CHECK_FALSE(network.AnyFault());
  for (std::size_t j = 0; j < drives.size(); ++j) {
    CAPTURE(j);
    CHECK(drives[j]->operation_enabled());
    CHECK(std::abs(drives[j]->position_actual_um() - targets_um[j]) <= 0.2);  // encoder: 0.1 um
    // The stage's true position differs by the unseen positioning error (5 +- 2 um, seeded).
    CHECK(std::abs(sim.drive(j).true_position_um() - targets_um[j]) < 15.0);
  }
}

TEST_CASE("A simulated stage keeps up when the master's frames arrive just before each drive step") {
  // ioct-drive-sim steps its drives on its own 1 ms grid; the master's 1 kHz tick drifts against it
  // and can sit just before the grid for seconds. A drive that took a frame's arrival as the end of a
  // step lost almost all of its motion time and tripped its following error (issue of a CI run).
  testing::SimulatedNetwork sim({1});
  CanopenNetwork network(sim.bus());
  Cia402DriveConfig config = Config(1);
  config.map_following_error_tpdo = true;
  Cia402Drive drive(config);
  network.AddDrive(drive);
  REQUIRE(network.ConfigureDrives(sim).ok());
  REQUIRE(network.StartDrives(sim.Now()).ok());
  drive.RequestPower(PowerTarget::kEnabled);
  sim.Advance(995us);  // from here on, every frame reaches the drive 5 us before its next step
  const double target_um = 300.0;
  double largest_following_error_um = 0.0;
  for (int tick = 0; tick < 400; ++tick) {
    (void)network.Poll(sim.Now());
    if (drive.operation_enabled()) {
      const double step = std::clamp(target_um - drive.target_um(), -1.0, 1.0);  // 1000 um/s
      REQUIRE(drive.WriteTarget(drive.target_um() + step).ok());
    }
    largest_following_error_um = std::max(largest_following_error_um, std::abs(drive.following_error_um()));
    REQUIRE(network.SendRpdos().ok());
    REQUIRE(network.SendSync().ok());
    sim.Advance(1ms);
  }
  CHECK_FALSE(network.AnyFault());
  CHECK(drive.target_um() == doctest::Approx(target_um));
  CHECK(std::abs(drive.position_actual_um() - target_um) <= 0.2);
  // 2 ms of stage lag at 1000 um/s, plus one tick: a few um, far from the 200 um window.
  CHECK(largest_following_error_um < 5.0);
}

TEST_CASE("CanopenNetwork reports a drive that goes silent within the TPDO timeout") {
  testing::SimulatedNetwork sim({1});
  CanopenNetwork network(sim.bus());
  Cia402Drive drive(Config(1));
  network.AddDrive(drive);
  REQUIRE(network.ConfigureDrives(sim).ok());
  REQUIRE(network.StartDrives(sim.Now()).ok());
  for (int tick = 0; tick < 20; ++tick) {
    (void)network.Poll(sim.Now());
    (void)network.SendRpdos();
    (void)network.SendSync();
    sim.Advance(1ms);
  }
  CHECK_FALSE(network.AnyFault());
  sim.SetSilent(true);
  int ticks = 0;
  while (!network.AnyFault() && ticks < 100) {
    (void)network.Poll(sim.Now());
    (void)network.SendRpdos();
    (void)network.SendSync();
    sim.Advance(1ms);
    ++ticks;
  }
  CHECK(drive.fault() == DriveFault::kTpdoLost);
  CHECK(ticks <= 7);
}

TEST_CASE("The cyclic path of CanopenNetwork and Cia402Drive never allocates") {
  StaticBus bus;
  CanopenNetwork network(bus);
  Cia402Drive a(Config(1));
  Cia402Drive b(Config(2));
  network.AddDrive(a);
  network.AddDrive(b);
  a.RequestPower(PowerTarget::kEnabled);
  b.RequestPower(PowerTarget::kEnabled);
  hal::TimePoint now = hal::TimePoint{} + 1s;
  a.StartSupervision(now);
  b.StartSupervision(now);
  testing::AllocationGuard guard;
  for (int tick = 0; tick < 1000; ++tick) {
    for (std::uint8_t node = 1; node <= 2; ++node) {
      CanFrame tpdo;
      tpdo.id = cob::kTpdo1 + node;
      tpdo.dlc = 6;
      WriteU16(&tpdo.data[0], tick < 3 ? 0x0221 : 0x0237);
      WriteU32(&tpdo.data[2], static_cast<std::uint32_t>(tick));
      tpdo.timestamp = now;
      bus.Inject(tpdo);
      CanFrame heartbeat = MakeHeartbeatFrame(node, NmtState::kOperational);
      heartbeat.timestamp = now;
      bus.Inject(heartbeat);
    }
    (void)network.Poll(now);
    (void)a.WriteTarget(tick * 0.1);
    (void)b.WriteTarget(1e9);  // rejected: the error path must not allocate either
    (void)network.SendRpdos();
    (void)network.SendSync();
    now += 1ms;
  }
  CHECK(guard.count() == 0);
  CHECK_FALSE(network.AnyFault());
  CHECK(bus.sent_count() == 3000);
}

TEST_CASE("The allocation guard itself sees a heap allocation") {
  testing::AllocationGuard guard;
  auto* volatile pointer = new int(42);
  delete pointer;
  CHECK(guard.count() >= 1);
}
