// The controller's cyclic thread and its safety I/O thread running at once, as ioct-controller starts
// them (ControllerThreads): the real CyclicLoop and MotionController on the real PosixClock, the real
// SafetyIoPoller and IoModule on the real LibmodbusPort, talking Modbus TCP over loopback to a libmodbus
// server thread that plays the safety I/O module. Only the drives are mocked (MockJointBus, touched by
// the cyclic thread alone). This test thread plays the communication thread: it sends the commands and
// reads the states and events. Run under TSan by tools/run_sanitizer_tests.sh (ioct_firmware_tests).
//
// The bounds in ticks follow from the design, not from this machine: a sample is trusted for
// safety_io_max_age after it was read, so from the moment the module first answers "E-stop pressed",
// every tick that starts later than safety_io_max_age after it holds either that answer (or a later one)
// or a sample older than that answer, which is stale: the drives are disabled by E_STOP or IO_LOST
// within safety_io_max_age / period ticks, plus the tick in progress and one for the grid.
#include "ioct/firmware/controller_threads.h"

#include <doctest/doctest.h>
#include <modbus.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "ioct/drivers/io_module.h"
#include "ioct/firmware/mock_joint_bus.h"
#include "ioct/hal/clock.h"
#include "ioct/hal/libmodbus_port.h"

namespace {

using namespace ioct;
using namespace ioct::firmware;
using namespace std::chrono_literals;
namespace io_map = ioct::drivers::io_map;

// The drives: a MockJointBus (cyclic thread only) that also counts the ticks and notes when the power
// target first went from enabled to disabled, in atomics other threads may read.
class ObservedJointBus final : public JointBus {
 public:
  ObservedJointBus() {
    const double q0[3] = {100.0, -200.0, 300.0};
    bus_ = std::make_unique<MockJointBus>(3, q0);
  }
  std::size_t joint_count() const override { return bus_->joint_count(); }
  void Read(TimePoint now, std::span<JointFeedback> feedback) override {
    ticks.fetch_add(1);
    bus_->Read(now, feedback);
  }
  bool bus_off() const override { return bus_->bus_off(); }
  bool contact_detected() const override { return bus_->contact_detected(); }
  void Write(JointPower power, std::span<const double> q_setpoint_um) override {
    if (power == JointPower::kDisabled && last_power.load() == JointPower::kEnabled &&
        first_disabled_tick.load() == 0)
      first_disabled_tick.store(ticks.load());
    last_power.store(power);
    bus_->Write(power, q_setpoint_um);
  }
  void ResetFaults() override { bus_->ResetFaults(); }

  std::atomic<std::uint64_t> ticks{0};  ///< ticks begun (Read calls)
  std::atomic<JointPower> last_power{JointPower::kDisabled};
  std::atomic<std::uint64_t> first_disabled_tick{0};  ///< 0: never disabled after being enabled

 private:
  std::unique_ptr<MockJointBus> bus_;
};

// The safety I/O module (docs/modbus_register_map.md) as a libmodbus TCP server thread on loopback, on a
// port the system picks. Its alive counter moves every 10 ms; the E-stop and pedal are set with Set().
// Stall() stops it answering (a module or a link that hangs: the poller's Modbus call blocks up to the
// port's response timeout). It notes the tick count of the bus when it answers.
class IoModuleServer {
 public:
  explicit IoModuleServer(const std::atomic<std::uint64_t>& ticks) : ticks_(ticks) {
    context_ = modbus_new_tcp("127.0.0.1", 0);
    REQUIRE(context_ != nullptr);
    mapping_ = modbus_mapping_new(io_map::kCoilCount, io_map::kInputCount, 1, io_map::kInputRegisterCount);
    REQUIRE(mapping_ != nullptr);
    listen_fd_ = modbus_tcp_listen(context_, 2);
    REQUIRE(listen_fd_ >= 0);
    sockaddr_in address{};
    socklen_t length = sizeof address;
    REQUIRE(::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&address), &length) == 0);
    port_ = ntohs(address.sin_port);
    mapping_->tab_input_registers[io_map::kRegisterDeviceId] = io_map::kDeviceId;
    thread_ = std::thread([this] { Serve(); });
  }
  ~IoModuleServer() {
    stop_.store(true);
    thread_.join();
    if (client_fd_ >= 0) ::close(client_fd_);
    ::close(listen_fd_);
    modbus_mapping_free(mapping_);
    modbus_free(context_);
  }
  std::string endpoint() const { return "tcp:127.0.0.1:" + std::to_string(port_); }

  /// Sets the inputs; returns the generation that WaitAnswered waits for.
  std::uint32_t Set(bool estop_pressed, bool pedal_pressed) {
    const std::uint32_t generation = (inputs_.load() >> 2) + 1;
    inputs_.store(generation << 2 | (estop_pressed ? 1u : 0u) | (pedal_pressed ? 2u : 0u));
    return generation;
  }
  /// The generation of the inputs of the last answer, and the tick count when the first answer with
  /// them was sent.
  std::uint32_t answered_generation() const { return answered_generation_.load(); }
  std::uint64_t first_answer_tick() const { return first_answer_tick_.load(); }
  std::uint64_t last_answer_tick() const { return last_answer_tick_.load(); }
  std::uint64_t answers() const { return answers_.load(); }
  /// Stops (true) or resumes answering. While stalled, requests wait unanswered in the socket.
  void Stall(bool stalled) {
    stalled_seen_.store(false);
    stalled_.store(stalled);
  }
  /// The server thread has seen the stall: no answer follows last_answer_tick() until Stall(false).
  bool stall_seen() const { return stalled_seen_.load(); }

 private:
  void Serve() {
    std::array<std::uint8_t, MODBUS_TCP_MAX_ADU_LENGTH> query{};
    auto next_count = std::chrono::steady_clock::now();
    while (!stop_.load()) {
      const auto now = std::chrono::steady_clock::now();
      while (now >= next_count) {
        ++mapping_->tab_input_registers[io_map::kRegisterAliveCounter];
        next_count += 10ms;
      }
      if (stalled_.load()) {
        stalled_seen_.store(true);
        std::this_thread::sleep_for(1ms);
        continue;
      }
      pollfd fds[2] = {{listen_fd_, POLLIN, 0}, {client_fd_, POLLIN, 0}};
      if (::poll(fds, client_fd_ >= 0 ? 2 : 1, 1) <= 0) continue;
      if (fds[0].revents & POLLIN) {  // a (re)connecting poller: it gave up the previous connection
        const int fd = ::accept(listen_fd_, nullptr, nullptr);
        if (fd >= 0) {
          if (client_fd_ >= 0) ::close(client_fd_);
          client_fd_ = fd;
        }
        continue;
      }
      if (client_fd_ < 0 || !(fds[1].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      modbus_set_socket(context_, client_fd_);
      const int length = modbus_receive(context_, query.data());
      if (length < 0) {
        ::close(client_fd_);
        client_fd_ = -1;
        continue;
      }
      if (length == 0) continue;
      const std::uint32_t inputs = inputs_.load();
      mapping_->tab_input_bits[io_map::kInputEstopChainClosed] = (inputs & 1u) ? 0 : 1;
      mapping_->tab_input_bits[io_map::kInputPedalDeadMan] = (inputs & 2u) ? 1 : 0;
      mapping_->tab_input_bits[io_map::kInputPedalApproval] = (inputs & 2u) ? 1 : 0;
      const std::uint64_t tick = ticks_.load();
      if (answered_generation_.load() != inputs >> 2) {
        first_answer_tick_.store(tick);
        answered_generation_.store(inputs >> 2);
      }
      last_answer_tick_.store(tick);
      if (modbus_reply(context_, query.data(), length, mapping_) >= 0) answers_.fetch_add(1);
    }
  }

  const std::atomic<std::uint64_t>& ticks_;
  modbus_t* context_ = nullptr;
  modbus_mapping_t* mapping_ = nullptr;
  int listen_fd_ = -1;
  int client_fd_ = -1;  // server thread only (and the destructor after it)
  std::uint16_t port_ = 0;
  std::atomic<std::uint32_t> inputs_{2u};  // generation 0: E-stop released, pedal pressed
  std::atomic<std::uint32_t> answered_generation_{0xFFFFFFFFu};
  std::atomic<std::uint64_t> first_answer_tick_{0};
  std::atomic<std::uint64_t> last_answer_tick_{0};
  std::atomic<std::uint64_t> answers_{0};
  std::atomic<bool> stalled_{false};
  std::atomic<bool> stalled_seen_{false};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// Unit tests ask for no real time (as root, mlockall would lock a sanitizer's shadow memory).
ControllerThreadsOptions NoRealtime() {
  ControllerThreadsOptions options;
  options.rt_priority = 0;
  return options;
}

HostCommand FaultReset(std::uint64_t challenge) {
  HostCommand command;
  command.kind = HostCommand::Kind::kFaultReset;
  command.fault_reset_challenge = challenge;
  return command;
}

hal::LibmodbusPortOptions PortOptions(std::chrono::milliseconds response_timeout) {
  hal::LibmodbusPortOptions options;
  options.response_timeout = response_timeout;
  return options;
}

// The controller's configuration here: the default, but a sample is trusted for 200 ms (as ioct-demo
// configures) rather than the robot's 30 ms. On the shared 2-core VM at a load average of 10, 2 runs in 5
// with 30 ms latched IO_LOST mid-plan: the poller thread, at normal priority beside the builds, was
// starved for longer (docs/safety.md, "Known gaps"). motion_controller_test.cc checks the 30 ms exactly.
ControllerConfig ThreadsTestConfig() {
  ControllerConfig config = DefaultControllerConfig();
  config.safety_io_max_age = 200ms;
  config.Validate();
  return config;
}

// The controller as ioct-controller assembles it, the drives mocked, both threads started.
struct ThreadsRig {
  ControllerConfig config = ThreadsTestConfig();
  std::unique_ptr<ControllerChannels> channels = std::make_unique<ControllerChannels>();
  ObservedJointBus bus;
  IoModuleServer server{bus.ticks};
  hal::PosixClock clock;
  hal::LibmodbusPort port;
  drivers::IoModule module{port, clock};
  std::vector<std::string> poller_lines;  // the I/O thread's log; read after Stop()
  SafetyIoPoller poller{module, *channels, clock, kSafetyIoPollInterval,
                        [this](std::string_view line) { poller_lines.emplace_back(line); }};
  MotionController controller{config, bus, *channels, SafetyIoSource::kModule};
  CyclicLoop loop{clock, controller, config.period};
  std::atomic<bool> stop{false};
  ControllerThreads threads{loop, &poller, NoRealtime()};

  std::vector<ControllerEvent> events;
  StateSnapshot state;  // the latest published
  bool have_state = false;

  /// `response_timeout`: how long one Modbus call of the I/O thread may block.
  explicit ThreadsRig(std::chrono::milliseconds response_timeout = 100ms)
      : port(hal::ParseModbusEndpoint(server.endpoint()), PortOptions(response_timeout)) {
    REQUIRE(module.Open().ok());
    REQUIRE(threads.Start(stop).ok());
  }
  ~ThreadsRig() { Stop(); }
  void Stop() {
    if (stop.exchange(true)) return;
    threads.Join();
    MESSAGE(bus.ticks.load() << " ticks of the cyclic thread, " << server.answers() << " Modbus answers");
  }

  // The communication thread's side: drain what the cyclic thread published.
  void Drain() {
    ControllerEvent event;
    while (channels->events.TryPop(&event)) events.push_back(event);
    StateSnapshot snapshot;
    while (channels->states.TryPop(&snapshot)) {
      state = snapshot;
      have_state = true;
    }
  }
  // Drains every millisecond until `done` or `timeout` (wall time) has passed; returns `done()`.
  bool WaitFor(const std::function<bool()>& done, std::chrono::milliseconds timeout = 10s) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      Drain();
      if (done()) return true;
      if (std::chrono::steady_clock::now() > end) return false;
      std::this_thread::sleep_for(1ms);
    }
  }
  // Waits until `count` more ticks have run; returns false after 20 s.
  bool WaitTicks(std::uint64_t count) {
    const std::uint64_t until = bus.ticks.load() + count;
    return WaitFor([&] { return bus.ticks.load() >= until; }, 20s);
  }
  void Send(HostCommand command) {
    command.aborts_before = channels->aborts.load();
    REQUIRE(channels->commands.TryPush(command));
  }
  // A plan from the current setpoint, `dz_um` along +z.
  PlanSegments Line(std::uint64_t id, double dz_um, double speed_um_per_s) const {
    PlanSegments plan;
    plan.plan_id = id;
    plan.segment_count = 1;
    Segment& s = plan.segments[0];
    s.sequence_number = 1;
    s.phase = Phase::kFreeSpace;
    s.start_R_um = state.setpoint_cp_R_um;
    s.end_R_um = s.start_R_um + Vec3(0, 0, dz_um);
    s.max_speed_um_per_s = speed_um_per_s;
    s.max_accel_um_per_s2 = 5000.0;
    return plan;
  }
  bool Reports(FaultCode code) const {
    for (std::size_t i = 0; i < state.fault_count; ++i) {
      if (state.faults[i].code == code) return true;
    }
    return false;
  }
  const ControllerEvent* Last(ControllerEvent::Kind kind) const {
    for (auto e = events.rbegin(); e != events.rend(); ++e) {
      if (e->kind == kind) return &*e;
    }
    return nullptr;
  }
  // The ticks within which a change on the module must have stopped the motion (file comment).
  std::uint64_t StopBoundTicks() const {
    return static_cast<std::uint64_t>(std::chrono::microseconds(config.safety_io_max_age) / config.period) +
           3;
  }
  // Enabled, then a plan of `dz_um` started and running with fresh samples for `ticks` ticks. Returns
  // the plan.
  PlanSegments StartPlanAndRun(std::uint64_t plan_id, double dz_um, double speed_um_per_s,
                               std::uint64_t ticks) {
    REQUIRE(WaitFor([&] { return have_state && state.operating_state == OperatingState::kEnabled; }));
    const PlanSegments plan = Line(plan_id, dz_um, speed_um_per_s);
    HostCommand command;
    command.kind = HostCommand::Kind::kStartPlan;
    command.plan = plan;
    Send(command);
    REQUIRE(WaitFor([&] { return Last(ControllerEvent::Kind::kPlanStarted) != nullptr; }));
    const double z0 = state.setpoint_cp_R_um.z();
    REQUIRE(WaitTicks(ticks));
    Drain();
    // Hundreds of cycles of both threads: fresh samples every 10 ms kept the plan running, no fault.
    CHECK(state.fault_count == 0);
    CHECK(state.is_busy);
    CHECK(state.operating_state == OperatingState::kEnabled);
    CHECK(state.setpoint_cp_R_um.z() > z0 + 10.0);
    CHECK(bus.first_disabled_tick.load() == 0);
    CHECK(server.answers() > ticks / 10);  // one answer per poll, 5 ticks; at least half of them
    return plan;
  }
};

}  // namespace

TEST_CASE(
    "With both controller threads running, an E-stop on the module disables the drives within "
    "safety_io_max_age and stays latched after its release") {
  ThreadsRig rig;
  rig.StartPlanAndRun(1, 3000.0, 500.0, 300);
  const std::uint32_t pressed = rig.server.Set(/*estop_pressed=*/true, /*pedal_pressed=*/true);
  REQUIRE(rig.WaitFor([&] { return rig.server.answered_generation() == pressed; }));
  const std::uint64_t answered_tick = rig.server.first_answer_tick();
  REQUIRE(rig.WaitFor([&] { return rig.bus.first_disabled_tick.load() != 0; }));
  const std::uint64_t reaction_ticks = rig.bus.first_disabled_tick.load() - answered_tick;
  MESSAGE("drives disabled " << reaction_ticks << " tick(s) after the module first answered E-stop pressed");
  CHECK(reaction_ticks <= rig.StopBoundTicks());
  REQUIRE(rig.WaitFor([&] { return rig.Reports(FaultCode::kEmergencyStop); }));
  const ControllerEvent* aborted = rig.Last(ControllerEvent::Kind::kPlanAborted);
  REQUIRE(aborted != nullptr);
  CHECK(aborted->plan_id == 1);
  // Released on the module: nothing restarts (ISO 13850), for hundreds of cycles.
  const std::uint32_t released = rig.server.Set(false, true);
  REQUIRE(rig.WaitFor([&] { return rig.server.answered_generation() == released; }));
  REQUIRE(rig.WaitTicks(250));
  rig.Drain();
  CHECK(rig.state.operating_state == OperatingState::kDisabled);
  CHECK(rig.Reports(FaultCode::kEmergencyStop));
  CHECK_FALSE(rig.state.is_busy);
  CHECK(rig.bus.last_power.load() == JointPower::kDisabled);
  // The operator's reset (HostLink verified it): enabled and idle, the plan not restarted.
  rig.Send(FaultReset(42));
  REQUIRE(rig.WaitFor([&] { return rig.Last(ControllerEvent::Kind::kFaultResetDone) != nullptr; }));
  CHECK(rig.Last(ControllerEvent::Kind::kFaultResetDone)->fault_reset_challenge == 42);
  REQUIRE(rig.WaitFor([&] { return rig.state.operating_state == OperatingState::kEnabled; }));
  const Vec3 held = rig.state.setpoint_cp_R_um;
  REQUIRE(rig.WaitTicks(100));
  rig.Drain();
  CHECK(rig.state.operating_state == OperatingState::kEnabled);
  CHECK_FALSE(rig.state.is_busy);
  CHECK(rig.state.fault_count == 0);
  CHECK((rig.state.setpoint_cp_R_um - held).norm() < 1e-9);
  CHECK(rig.state.plans_completed == 0);
  rig.Stop();
  CHECK(rig.loop.statistics().compute.count() > 500);
}

TEST_CASE(
    "With both controller threads running, releasing the pedal pauses the plan, which holds and "
    "resumes to its end point when pressed again") {
  ThreadsRig rig;
  const PlanSegments plan = rig.StartPlanAndRun(2, 1500.0, 1000.0, 200);
  const std::uint32_t released = rig.server.Set(/*estop_pressed=*/false, /*pedal_pressed=*/false);
  REQUIRE(rig.WaitFor([&] { return rig.server.answered_generation() == released; }));
  const std::uint64_t answered_tick = rig.server.first_answer_tick();
  REQUIRE(rig.WaitFor([&] { return rig.state.operating_state == OperatingState::kPaused; }));
  // Seen in a published state (one every state period), so the bound grows by that many ticks.
  const std::uint64_t publish_ticks =
      static_cast<std::uint64_t>(std::chrono::microseconds(rig.config.state_period) / rig.config.period);
  const std::uint64_t seen_ticks = rig.state.tick_count - answered_tick;
  MESSAGE("paused state published " << seen_ticks
                                    << " tick(s) after the module first answered pedal released");
  CHECK(seen_ticks <= rig.StopBoundTicks() + publish_ticks);
  CHECK(rig.state.fault_count == 0);
  // Stopped under control (stop_decel 10 mm/s^2 from 1 mm/s: 0.1 s, 50 ticks), then held.
  REQUIRE(rig.WaitTicks(80));
  rig.Drain();
  const Vec3 held = rig.state.setpoint_cp_R_um;
  REQUIRE(rig.WaitTicks(150));
  rig.Drain();
  CHECK(rig.state.operating_state == OperatingState::kPaused);
  CHECK(rig.state.is_busy);
  CHECK((rig.state.setpoint_cp_R_um - held).norm() < 1e-9);
  CHECK(rig.bus.last_power.load() == JointPower::kEnabled);
  CHECK(held.z() < plan.segments[0].end_R_um.z() - 100.0);
  // Pressed again: resumes and completes at exactly the plan's end point.
  (void)rig.server.Set(false, true);
  REQUIRE(rig.WaitFor([&] { return rig.Last(ControllerEvent::Kind::kPlanCompleted) != nullptr; }, 20s));
  CHECK(rig.Last(ControllerEvent::Kind::kPlanCompleted)->plan_id == 2);
  CHECK(rig.Last(ControllerEvent::Kind::kPlanAborted) == nullptr);
  REQUIRE(rig.WaitFor([&] { return !rig.state.is_busy; }));
  CHECK((rig.state.setpoint_cp_R_um - plan.segments[0].end_R_um).norm() < 1e-9);
  CHECK(rig.state.fault_count == 0);
  CHECK(rig.state.plans_completed == 1);
  CHECK(rig.bus.first_disabled_tick.load() == 0);
}

TEST_CASE(
    "With both controller threads running, a safety I/O thread stuck in a Modbus call lets the "
    "samples go stale and the cyclic thread latches IO_LOST within safety_io_max_age") {
  // One Modbus call may block 1 s here: far beyond the 200 ms a sample is trusted.
  ThreadsRig rig(1000ms);
  REQUIRE(rig.config.safety_io_max_age == 200ms);
  rig.StartPlanAndRun(3, 3000.0, 500.0, 300);
  rig.server.Stall(true);
  REQUIRE(rig.WaitFor([&] { return rig.server.stall_seen(); }));
  const std::uint64_t last_answer_tick = rig.server.last_answer_tick();
  REQUIRE(rig.WaitFor([&] { return rig.bus.first_disabled_tick.load() != 0; }));
  const std::uint64_t reaction_ticks = rig.bus.first_disabled_tick.load() - last_answer_tick;
  MESSAGE("drives disabled " << reaction_ticks << " tick(s) after the module's last answer");
  CHECK(reaction_ticks <= rig.StopBoundTicks());
  REQUIRE(rig.WaitFor([&] { return rig.Reports(FaultCode::kIoLost); }));
  const FaultRecord* record = nullptr;
  for (std::size_t i = 0; i < rig.state.fault_count; ++i) {
    if (rig.state.faults[i].code == FaultCode::kIoLost) record = &rig.state.faults[i];
  }
  REQUIRE(record != nullptr);
  // Latched for the sample's age (a failed read would say 0: none can fail before 1 s).
  CHECK(record->limit == doctest::Approx(200.0));
  CHECK(record->value > 200.0);
  CHECK(record->value < 1000.0);
  const ControllerEvent* aborted = rig.Last(ControllerEvent::Kind::kPlanAborted);
  REQUIRE(aborted != nullptr);
  CHECK(aborted->fault.code == FaultCode::kIoLost);
  CHECK(rig.state.operating_state == OperatingState::kDisabled);
  // Stalled past the poller's 1 s response timeout (a failed read, a reconnect that waits too), then
  // the module answers again: still latched.
  REQUIRE(rig.WaitTicks(600));
  const std::uint64_t answers = rig.server.answers();
  rig.server.Stall(false);
  REQUIRE(rig.WaitFor([&] { return rig.server.answers() > answers + 20; }));
  REQUIRE(rig.WaitTicks(100));
  rig.Drain();
  CHECK(rig.Reports(FaultCode::kIoLost));
  CHECK(rig.state.operating_state == OperatingState::kDisabled);
  CHECK_FALSE(rig.state.is_busy);
  // The operator's reset, with fresh samples: enabled and idle.
  rig.Send(FaultReset(43));
  REQUIRE(rig.WaitFor([&] { return rig.Last(ControllerEvent::Kind::kFaultResetDone) != nullptr; }));
  REQUIRE(rig.WaitFor([&] { return rig.state.operating_state == OperatingState::kEnabled; }));
  CHECK_FALSE(rig.state.is_busy);
  rig.Stop();
  // The I/O thread told of the loss and of the recovery.
  bool lost = false;
  bool again = false;
  for (const std::string& line : rig.poller_lines) {
    lost = lost || line.find("safety I/O lost") != std::string::npos;
    again = again || line.find("safety I/O answering again") != std::string::npos;
  }
  CHECK(lost);
  CHECK(again);
}
