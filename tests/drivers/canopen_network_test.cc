#include "ioct/drivers/canopen_network.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <stdexcept>
#include <utility>
#include <vector>

#include "allocation_guard.h"
#include "ioct/drivers/emcy.h"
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
  CanopenNetworkOptions options;
  options.heartbeat_node_id = 127;
  options.heartbeat_period = 20ms;
  CanopenNetwork network(bus, options);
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
    (void)network.SendHeartbeat(now);
    now += 1ms;
  }
  CHECK(guard.count() == 0);
  CHECK_FALSE(network.AnyFault());
  CHECK(bus.sent_count() == 3000 + 50);  // RPDOs and SYNCs, and a heartbeat every 20 ms
}

namespace {

Cia402DriveConfig SupervisedConfig(std::uint8_t node) {
  Cia402DriveConfig config = Config(node);
  config.master_node_id = 127;
  config.master_heartbeat_timeout = 100ms;
  return config;
}

CanopenNetworkOptions MasterHeartbeat() {
  CanopenNetworkOptions options;
  options.heartbeat_node_id = 127;
  options.heartbeat_period = 20ms;
  return options;
}

// A bus in front of a SimulatedNetwork whose drives answer `delay` late, as a loaded bus and slow
// drives do: a receive that finds nothing due waits (moves the simulated time) up to its timeout. It
// records when the master's heartbeats (0x77F) went out.
class SlowDrivesBus final : public hal::CanBus {
 public:
  SlowDrivesBus(testing::SimulatedNetwork& sim, std::chrono::milliseconds delay) : sim_(sim), delay_(delay) {}
  hal::HalStatus Send(const CanFrame& frame) override {
    if (frame.id == 0x77F) heartbeat_times_.push_back(sim_.Now());
    return sim_.bus().Send(frame);
  }
  hal::HalStatus Receive(CanFrame& frame, std::chrono::microseconds timeout) override {
    const hal::TimePoint until = sim_.Now() + timeout;
    while (true) {
      CanFrame arrived;
      while (sim_.bus().Receive(arrived, 0us).ok()) pending_.push_back({sim_.Now() + delay_, arrived});
      if (!pending_.empty() && pending_.front().first <= sim_.Now()) {
        frame = pending_.front().second;
        pending_.pop_front();
        return hal::HalStatus::Ok();
      }
      if (sim_.Now() >= until) return hal::HalStatus(hal::HalCode::kTimeout, "nothing due");
      const hal::TimePoint next = pending_.empty() ? until : std::min(until, pending_.front().first);
      sim_.SleepUntil(std::max(next, sim_.Now() + 100us));
    }
  }
  hal::HalStatus SetFilters(std::span<const hal::CanFilter>) override { return hal::HalStatus::Ok(); }
  hal::CanBusState State() const override { return hal::CanBusState::kErrorActive; }
  std::string_view Name() const override { return "slow drives"; }
  const std::vector<hal::TimePoint>& heartbeat_times() const { return heartbeat_times_; }

 private:
  testing::SimulatedNetwork& sim_;
  std::chrono::milliseconds delay_;
  std::deque<std::pair<hal::TimePoint, CanFrame>> pending_;
  std::vector<hal::TimePoint> heartbeat_times_;
};

}  // namespace

TEST_CASE("CanopenNetwork refuses drives that would supervise a heartbeat it does not produce") {
  hal::MockCanBus bus;
  Cia402Drive supervised(SupervisedConfig(1));
  CanopenNetwork silent(bus);  // no heartbeat of its own
  CHECK_THROWS_AS(silent.AddDrive(supervised), std::invalid_argument);
  CanopenNetworkOptions other = MasterHeartbeat();
  other.heartbeat_node_id = 100;
  CanopenNetwork elsewhere(bus, other);
  CHECK_THROWS_AS(elsewhere.AddDrive(supervised), std::invalid_argument);
  CanopenNetworkOptions slow = MasterHeartbeat();
  slow.heartbeat_period = 100ms;  // not shorter than the drive's 100 ms consumer time
  CanopenNetwork too_slow(bus, slow);
  CHECK_THROWS_AS(too_slow.AddDrive(supervised), std::invalid_argument);
  CanopenNetwork master(bus, MasterHeartbeat());
  Cia402Drive on_master_node(Config(127));
  CHECK_THROWS_AS(master.AddDrive(on_master_node), std::invalid_argument);
  CHECK_NOTHROW(master.AddDrive(supervised));
  CanopenNetworkOptions bad = MasterHeartbeat();
  bad.heartbeat_node_id = 128;
  CHECK_THROWS_AS(CanopenNetwork(bus, bad), std::invalid_argument);
  bad = MasterHeartbeat();
  bad.heartbeat_period = 0ms;
  CHECK_THROWS_AS(CanopenNetwork(bus, bad), std::invalid_argument);
}

TEST_CASE(
    "CanopenNetwork keeps its heartbeat going through a slow start-up, so supervising drives stay quiet") {
  testing::SimulatedNetwork sim({1, 2, 3});
  SlowDrivesBus bus(sim, 15ms);  // every SDO answer 15 ms late: the start-up takes over a second
  CanopenNetwork network(bus, MasterHeartbeat());
  std::vector<std::unique_ptr<Cia402Drive>> drives;
  for (std::uint8_t node = 1; node <= 3; ++node) {
    drives.push_back(std::make_unique<Cia402Drive>(SupervisedConfig(node)));
    network.AddDrive(*drives.back());
  }
  const hal::TimePoint start = sim.Now();
  const DriverStatus configured = network.ConfigureDrives(sim);
  REQUIRE_MESSAGE(configured.ok(), configured.ToString());
  CHECK(sim.Now() - start > 1s);
  REQUIRE(network.StartDrives(sim.Now()).ok());
  const std::vector<hal::TimePoint>& beats = bus.heartbeat_times();
  REQUIRE(beats.size() > 50);
  std::chrono::nanoseconds largest_gap{0};
  for (std::size_t i = 1; i < beats.size(); ++i) largest_gap = std::max(largest_gap, beats[i] - beats[i - 1]);
  CHECK(largest_gap <= 26ms);  // the 20 ms period, late by at most one 5 ms wait slice (and a 1 ms step)
  for (std::size_t j = 0; j < 3; ++j) {
    CAPTURE(j);
    CHECK(sim.drive(j).heartbeat_events() == 0);
  }
  CHECK_FALSE(network.AnyFault());
}

TEST_CASE(
    "Simulated drives quick-stop by themselves when the master goes silent mid-motion, and report EMCY "
    "0x8130") {
  testing::SimulatedNetwork sim({1, 2});
  CanopenNetwork network(sim.bus(), MasterHeartbeat());
  std::vector<std::unique_ptr<Cia402Drive>> drives;
  for (std::uint8_t node = 1; node <= 2; ++node) {
    drives.push_back(std::make_unique<Cia402Drive>(SupervisedConfig(node)));
    network.AddDrive(*drives.back());
  }
  REQUIRE(network.ConfigureDrives(sim).ok());
  REQUIRE(network.StartDrives(sim.Now()).ok());
  for (auto& drive : drives) drive->RequestPower(PowerTarget::kEnabled);
  // The master's cycle at 1 kHz: a ramp at 500 um/s on both joints.
  const auto tick = [&](bool poll, bool heartbeat) {
    if (poll) (void)network.Poll(sim.Now());
    for (auto& drive : drives) {
      if (drive->operation_enabled() && !drive->faulted()) (void)drive->WriteTarget(drive->target_um() + 0.5);
    }
    (void)network.SendRpdos();
    (void)network.SendSync();
    if (heartbeat) (void)network.SendHeartbeat(sim.Now());
    sim.Advance(1ms);
  };
  for (int t = 0; t < 1000; ++t) tick(true, true);
  CHECK_FALSE(network.AnyFault());
  for (std::size_t j = 0; j < 2; ++j) {
    CHECK(sim.drive(j).power_state() == PowerState::kOperationEnabled);  // with heartbeats: running
    CHECK(sim.drive(j).heartbeat_events() == 0);
    CHECK(drives[j]->position_actual_um() > 400.0);
  }
  const hal::TimePoint last = network.heartbeat()->last_sent();

  SUBCASE("the whole master stops (a crash): no SYNC, RPDO or heartbeat") {
    sim.SleepUntil(last + 100ms);  // the drives' consumer time, from the last heartbeat
    CHECK(sim.drive(0).power_state() == PowerState::kOperationEnabled);
    sim.Advance(2ms);
    for (std::size_t j = 0; j < 2; ++j) {
      CAPTURE(j);
      CHECK(sim.drive(j).power_state() == PowerState::kQuickStopActive);
      CHECK(sim.drive(j).heartbeat_events() == 1);
    }
    sim.Advance(100ms);
    CHECK(sim.drive(0).power_state() == PowerState::kSwitchOnDisabled);
    // The drives said why; a master that comes back (or the next one) latches it.
    (void)network.Poll(sim.Now());
    for (std::size_t j = 0; j < 2; ++j) {
      CAPTURE(j);
      CHECK(drives[j]->fault() == DriveFault::kEmcy);
      CHECK(drives[j]->last_emcy().error_code == emcy_code::kLifeGuardHeartbeat);
      CHECK(drives[j]->last_emcy().error_register == 0x11);
    }
  }
  SUBCASE("only the heartbeat stops: the drives stop although enable and new targets keep coming") {
    // The master neither hears the drives nor stops ramping (it does not Poll): only their own
    // supervision can stop them.
    std::array<double, 2> at_stop{};
    for (int t = 0; t < 400; ++t) {
      tick(false, false);
      for (std::size_t j = 0; j < 2; ++j) {
        if (at_stop[j] == 0.0 && sim.drive(j).power_state() != PowerState::kOperationEnabled) {
          at_stop[j] = sim.drive(j).position_actual_counts() / 10.0;
          CHECK(sim.Now() - last > 100ms);
          CHECK(sim.Now() - last <= 102ms);
        }
      }
    }
    CHECK(drives[0]->target_um() > 600.0);  // the master ramped on for 400 ms
    for (std::size_t j = 0; j < 2; ++j) {
      CAPTURE(j);
      CHECK(at_stop[j] != 0.0);
      CHECK(sim.drive(j).power_state() == PowerState::kSwitchOnDisabled);
      CHECK(std::abs(sim.drive(j).position_actual_counts() / 10.0 - at_stop[j]) <
            2.0);  // stopped, not following
    }
    int emcys = 0;
    CanFrame frame;
    while (sim.bus().Receive(frame, 0us).ok()) {
      if (const auto emcy = DecodeEmcy(frame)) {
        CHECK(emcy->error_code == 0x8130);
        ++emcys;
      }
    }
    CHECK(emcys == 2);
  }
}

TEST_CASE(
    "Simulated drives quick-stop by themselves when only the master's RPDOs stop, and report EMCY 0x8250") {
  // A master whose cycle goes on (SYNC, heartbeat) but whose RPDOs no longer reach the drives: the
  // heartbeat supervision cannot see it, the RPDO deadline (0x1400:05) does.
  testing::SimulatedNetwork sim({1, 2});
  CanopenNetwork network(sim.bus(), MasterHeartbeat());
  std::vector<std::unique_ptr<Cia402Drive>> drives;
  for (std::uint8_t node = 1; node <= 2; ++node) {
    Cia402DriveConfig config = SupervisedConfig(node);
    config.rpdo_timeout = 30ms;
    drives.push_back(std::make_unique<Cia402Drive>(config));
    network.AddDrive(*drives.back());
  }
  REQUIRE(network.ConfigureDrives(sim).ok());
  REQUIRE(network.StartDrives(sim.Now()).ok());
  for (auto& drive : drives) drive->RequestPower(PowerTarget::kEnabled);
  hal::TimePoint last_rpdo{};
  const auto tick = [&](bool rpdos) {
    for (auto& drive : drives) {
      if (drive->operation_enabled() && !drive->faulted()) (void)drive->WriteTarget(drive->target_um() + 0.5);
    }
    if (rpdos) {
      (void)network.SendRpdos();
      last_rpdo = sim.Now();
    }
    (void)network.SendSync();
    (void)network.SendHeartbeat(sim.Now());
    sim.Advance(1ms);
  };
  for (int t = 0; t < 500; ++t) {
    (void)network.Poll(sim.Now());
    tick(true);
  }
  CHECK_FALSE(network.AnyFault());
  for (std::size_t j = 0; j < 2; ++j) {
    REQUIRE(sim.drive(j).power_state() == PowerState::kOperationEnabled);
    CHECK(sim.drive(j).rpdo_timeouts() == 0);
  }
  sim.Drain();
  std::array<double, 2> at_stop{};
  for (int t = 0; t < 300; ++t) {
    tick(false);  // no Poll: the master does not react; only the drives' own deadline can stop them
    for (std::size_t j = 0; j < 2; ++j) {
      if (at_stop[j] == 0.0 && sim.drive(j).power_state() != PowerState::kOperationEnabled) {
        at_stop[j] = sim.drive(j).position_actual_counts() / 10.0;
        CHECK(sim.Now() - last_rpdo > 30ms);
        CHECK(sim.Now() - last_rpdo <= 32ms);
      }
    }
  }
  for (std::size_t j = 0; j < 2; ++j) {
    CAPTURE(j);
    CHECK(at_stop[j] != 0.0);
    CHECK(sim.drive(j).power_state() == PowerState::kSwitchOnDisabled);
    CHECK(sim.drive(j).rpdo_timeouts() == 1);
    CHECK(sim.drive(j).heartbeat_events() == 0);  // the heartbeat went on throughout
  }
  // The master latches what the drives said.
  (void)network.Poll(sim.Now());
  for (std::size_t j = 0; j < 2; ++j) {
    CAPTURE(j);
    CHECK(drives[j]->fault() == DriveFault::kEmcy);
    CHECK(drives[j]->last_emcy().error_code == emcy_code::kRpdoTimeout);
    CHECK(drives[j]->last_emcy().error_register == 0x11);
  }
}

TEST_CASE("CanopenNetwork::ReleaseDrives ends the supervision of every drive") {
  testing::SimulatedNetwork sim({1, 2});
  CanopenNetwork network(sim.bus(), MasterHeartbeat());
  Cia402DriveConfig supervised = SupervisedConfig(1);
  supervised.rpdo_timeout = 30ms;  // the RPDO deadline ends with the release too
  Cia402Drive a(supervised);
  supervised.node_id = 2;
  Cia402Drive b(supervised);
  network.AddDrive(a);
  network.AddDrive(b);
  REQUIRE(network.ConfigureDrives(sim).ok());
  REQUIRE(network.StartDrives(sim.Now()).ok());
  a.RequestPower(PowerTarget::kEnabled);
  b.RequestPower(PowerTarget::kEnabled);
  for (int t = 0; t < 100; ++t) {
    (void)network.Poll(sim.Now());
    (void)network.SendRpdos();
    (void)network.SendSync();
    (void)network.SendHeartbeat(sim.Now());
    sim.Advance(1ms);
  }
  REQUIRE(sim.drive(0).power_state() == PowerState::kOperationEnabled);
  REQUIRE(network.ReleaseDrives(sim).ok());
  sim.Advance(1000ms);  // silence after the release is not a loss
  CHECK(sim.drive(0).heartbeat_events() == 0);
  CHECK(sim.drive(1).heartbeat_events() == 0);
  CHECK(sim.drive(0).rpdo_timeouts() == 0);
  CHECK(sim.drive(1).rpdo_timeouts() == 0);
  CHECK(sim.drive(0).power_state() == PowerState::kOperationEnabled);
}

TEST_CASE("The allocation guard itself sees a heap allocation") {
  testing::AllocationGuard guard;
  auto* volatile pointer = new int(42);
  delete pointer;
  CHECK(guard.count() >= 1);
}
