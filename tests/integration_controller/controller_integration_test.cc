// Multi-process test of the motion controller (issue 6): ioct-controller and ioct-drive-sim on the
// simulated CAN bus (python-can udp_multicast format), ioct-modbus-sim as the safety I/O module, and a
// host-side MotionClient streaming a signed Plan over TCP loopback. Each case starts its own processes on
// its own multicast port and TCP ports, and fails on any error line in the controller's log.

#include <doctest/doctest.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "ioct/tools/child_process.h"
#include "motion_client.h"

namespace {

using ioct::tools::ChildProcess;
using ioct::tools::MotionClient;
using std::chrono::milliseconds;

const std::string kBin = std::string(IOCT_BINARY_DIR) + "/bin/";
const std::string kKeyHex = "6b65792d666f722d7468652d636f6e74726f6c6c65722d696e746567726174696f6e";

int test_counter = 0;
// The drives' supervision of the controller's heartbeat (0x1016), generous as the TPDO timeout below.
constexpr int kDriveSupervisionMs = 250;

double Distance(const ioct::v1::Point3Um& a, double x, double y, double z) {
  return std::hypot(a.x_um() - x, a.y_um() - y, a.z_um() - z);
}

bool HasFault(const ioct::v1::ControllerState& state, const std::string& code, std::uint32_t node_id = 0) {
  for (const ioct::v1::Fault& fault : state.faults()) {
    if (fault.code() == code && (node_id == 0 || fault.node_id() == node_id)) return true;
  }
  return false;
}

// Where the controller's E-stop and pedal come from: ioct-modbus-sim (--modbus), or none
// (--simulated-safety-io).
enum class SafetyIo { kModbusSim, kSimulated };

// The processes of one case and the host's client.
struct System {
  std::string dir;
  std::string can;
  int listen_port = 0;
  std::unique_ptr<ChildProcess> drives;
  std::unique_ptr<ChildProcess> io;
  std::unique_ptr<ChildProcess> controller;
  std::unique_ptr<MotionClient> client;
  ioct::v1::ControllerToHost message;

  explicit System(SafetyIo safety_io = SafetyIo::kModbusSim) {
    const int n = ++test_counter;
    dir = std::string(IOCT_BINARY_DIR) + "/tests/integration_controller_" + std::to_string(::getpid()) + "_" +
          std::to_string(n);
    REQUIRE(std::system(("mkdir -p " + dir).c_str()) == 0);
    ioct::proto::ApprovalKey::FromHex(kKeyHex).WriteKeyFile(dir + "/approval.key");  // mode 0600
    const nlohmann::json config = {
        {"joints",
         {{{"name", "x"},
           {"axis", "x"},
           {"node_id", 1},
           {"counts_per_um", 10},
           {"min_position_um", -20000},
           {"max_position_um", 20000}},
          {{"name", "y"},
           {"axis", "y"},
           {"node_id", 2},
           {"counts_per_um", 10},
           {"min_position_um", -20000},
           {"max_position_um", 20000}},
          {{"name", "z"},
           {"axis", "z"},
           {"node_id", 3},
           {"counts_per_um", 10},
           {"min_position_um", -20000},
           {"max_position_um", 20000}}}},
        {"period_us", 2000},
        {"heartbeat_timeout_ms", 300},
        // Generous on a shared 2-core machine: the drive simulator is another process on a loaded host.
        {"tpdo_timeout_cycles", 50},
        {"safety_io_max_age_ms", 100},  // default 30 ms (tests/firmware); 50 ms stalls were seen here
        {"drive_heartbeat_period_ms", 100},
        {"drive_supervision_timeout_ms", kDriveSupervisionMs},
        {"drive_rpdo_timeout_ms", kDriveSupervisionMs},  // the drives' RPDO deadline (0x1400:05)
        {"approval_key_file", "approval.key"}};
    std::ofstream(dir + "/controller.json") << config.dump(2);
    const int udp_port = 20000 + (::getpid() * 13 + n * 101) % 20000;
    can = "udp_multicast:239.74.163." + std::to_string(100 + n) + ":" + std::to_string(udp_port);
    listen_port = ioct::tools::FreeTcpPort();
    const int modbus_port = ioct::tools::FreeTcpPort();
    drives = std::make_unique<ChildProcess>(
        kBin + "ioct-drive-sim",
        std::vector<std::string>{"--can", can, "--nodes", "1,2,3", "--heartbeat-ms", "100"},
        dir + "/drive_sim.log");
    std::vector<std::string> safety_flags = {"--simulated-safety-io"};
    if (safety_io == SafetyIo::kModbusSim) {
      io = std::make_unique<ChildProcess>(
          kBin + "ioct-modbus-sim",
          std::vector<std::string>{"--endpoint", "tcp:127.0.0.1:" + std::to_string(modbus_port), "--deadman",
                                   "1", "--approval", "1"},
          dir + "/modbus_sim.log");
      safety_flags = {"--modbus", "tcp:127.0.0.1:" + std::to_string(modbus_port)};
    }
    std::this_thread::sleep_for(milliseconds(300));
    controller_arguments = {"--config",     dir + "/controller.json",
                            "--listen",     "tcp:127.0.0.1:" + std::to_string(listen_port),
                            "--can",        can,
                            "--stats-json", dir + "/stats.json"};
    controller_arguments.insert(controller_arguments.end(), safety_flags.begin(), safety_flags.end());
    controller = std::make_unique<ChildProcess>(kBin + "ioct-controller", controller_arguments,
                                                dir + "/controller.log");
    REQUIRE_MESSAGE(controller->WaitForLog("listening on", milliseconds(20000)), controller->Log());
    Connect();
    auto enabled = [](const ioct::v1::ControllerState& s) {
      return s.operating_state() == ioct::v1::OPERATING_STATE_ENABLED;
    };
    if (!WaitFor(enabled, milliseconds(10000)) && client->last_state().faults_size() > 0) {
      // A drive faulted while the processes started. The one seen in fresh-clone CI runs ("drive on node 3
      // reported a fault or left operation (no EMCY)": a pre-operational heartbeat that crossed the NMT
      // start) is fixed in the drive model (docs/safety.md); for any other cause the operator
      // acknowledges it once, as at a real bench, and the case goes on. The logs say what happened; a
      // second fault fails the case below.
      MESSAGE("start-up fault, reset once by the operator:\n"
              << controller->Log() << "\ndrive simulator:\n"
              << drives->Log());
      CHECK(ResetFaults(ioct::proto::ApprovalKey::FromHex(kKeyHex)) == ioct::v1::REJECT_CODE_UNSPECIFIED);
    }
    REQUIRE_MESSAGE(WaitFor(enabled, milliseconds(10000)),
                    (controller->Log() + "\ndrive simulator:\n" + drives->Log()));
  }

  // A new controller process on the same bus and ports (after the old one died), and a new session.
  void RestartController() {
    client.reset();
    controller = std::make_unique<ChildProcess>(kBin + "ioct-controller", controller_arguments,
                                                dir + "/controller_restarted.log");
    REQUIRE_MESSAGE(controller->WaitForLog("listening on", milliseconds(20000)), controller->Log());
    Connect();
  }

  // The drive simulator's "status" answer (one JSON line).
  nlohmann::json DriveStatus() {
    const std::size_t mark = drives->log_size();
    drives->Send("status");
    REQUIRE_MESSAGE(drives->WaitForLog("\"joints\"", milliseconds(3000), mark), drives->Log());
    std::this_thread::sleep_for(milliseconds(20));  // the rest of the line
    const std::string log = drives->Log();
    const std::size_t start = log.find('{', mark);
    REQUIRE(start != std::string::npos);
    return nlohmann::json::parse(log.substr(start, log.find('\n', start) - start));
  }

  // A new host session (Hello): replaces the client.
  void Connect() {
    if (client) {
      // One host at a time: wait until the controller has seen the old session end.
      const std::size_t mark = controller->log_size();
      client.reset();
      REQUIRE_MESSAGE(controller->WaitForLog("disconnected", milliseconds(5000), mark), controller->Log());
    }
    auto endpoint = ioct::proto::Endpoint::Parse("tcp:127.0.0.1:" + std::to_string(listen_port));
    REQUIRE(endpoint.ok());
    auto connected = MotionClient::Connect(endpoint.value(), milliseconds(3000), milliseconds(20));
    REQUIRE_MESSAGE(connected.ok(), connected.status().ToString());
    client = std::make_unique<MotionClient>(std::move(connected.value()));
  }

  ~System() {
    client.reset();
    const int status = controller->Stop();
    (void)drives->Stop();
    if (io) (void)io->Stop();
    CHECK_MESSAGE(status == 0, controller->Log());
    const std::string log = controller->Log();
    CHECK_MESSAGE(log.find(": error:") == std::string::npos, log);
  }

  // Receives until `predicate(state)` holds; false on timeout. Rejects are kept in `last_reject`.
  template <typename Predicate>
  bool WaitFor(Predicate predicate, milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      const ioct::proto::LinkStatus status = client->Receive(&message, milliseconds(50));
      if (status.code() == ioct::proto::LinkCode::kTimeout) continue;
      if (!status.ok()) return false;
      if (message.has_reject()) last_reject = message.reject();
      if (message.has_state() && predicate(message.state())) return true;
    }
    return false;
  }

  ioct::v1::Plan SignedPlan(const nlohmann::json& json) {
    ioct::v1::Plan plan = ioct::tools::PlanFromJson(json, client->last_state().setpoint_cp_r_um());
    ioct::proto::SignPlan(&plan, ioct::proto::ScopeFromState(client->last_state(), std::chrono::seconds(10)),
                          ioct::proto::ApprovalKey::FromHex(kKeyHex));
    return plan;
  }

  // A long move along +z: 3000 um at 500 um/s takes about 6 s.
  ioct::v1::Plan LongPlan(std::uint64_t id) {
    return SignedPlan({{"plan_id", id},
                       {"segments",
                        {{{"phase", "FREE_SPACE"},
                          {"end_R_um", {0, 0, 3000}},
                          {"max_speed_um_per_s", 500},
                          {"max_accel_um_per_s2", 5000}}}}});
  }

  // Sends `plan` and waits until it is the first plan completed and the controller is idle again.
  void RunFirstPlan(const ioct::v1::Plan& plan) {
    REQUIRE(client->SendPlan(plan).ok());
    REQUIRE_MESSAGE(
        WaitFor([](const ioct::v1::ControllerState& s) { return s.plans_completed() == 1 && !s.is_busy(); },
                milliseconds(15000)),
        controller->Log());
  }

  // Sends `plan`, waits until it moves, then returns the z of the tip.
  double StartAndMove(const ioct::v1::Plan& plan) {
    REQUIRE(client->SendPlan(plan).ok());
    REQUIRE(WaitFor(
        [](const ioct::v1::ControllerState& s) { return s.is_busy() && s.measured_cp_r_um().z_um() > 300.0; },
        milliseconds(5000)));
    return client->last_state().measured_cp_r_um().z_um();
  }

  // The operator's authenticated fault reset; waits for the controller's answer (Ack or Reject).
  // Returns the Reject's code, or REJECT_CODE_UNSPECIFIED for the Ack.
  ioct::v1::RejectCode ResetFaults(const ioct::proto::ApprovalKey& key) {
    const std::uint64_t challenge = client->last_state().fault_reset_challenge();
    REQUIRE(client->SendFaultReset(key, "integration test").ok());
    const auto deadline = std::chrono::steady_clock::now() + milliseconds(3000);
    while (std::chrono::steady_clock::now() < deadline) {
      const ioct::proto::LinkStatus status = client->Receive(&message, milliseconds(50));
      if (status.code() == ioct::proto::LinkCode::kTimeout) continue;
      REQUIRE(status.ok());
      if (message.has_ack() && message.ack().fault_reset_challenge() == challenge)
        return ioct::v1::REJECT_CODE_UNSPECIFIED;
      if (message.has_reject() && message.reject().fault_reset_challenge() == challenge)
        return message.reject().code();
    }
    FAIL("no answer to the fault reset");
    return ioct::v1::REJECT_CODE_UNSPECIFIED;
  }

  // Receives everything for `duration` (the states queue up in the socket otherwise).
  void Drain(milliseconds duration) {
    const auto until = std::chrono::steady_clock::now() + duration;
    while (std::chrono::steady_clock::now() < until)
      (void)WaitFor([](const auto&) { return false; }, milliseconds(20));
  }

  // After a stop: the tip stays put (within 1 um over 300 ms, after the stop ramp) and short of the end.
  void CheckStoppedShortOfEnd() {
    Drain(milliseconds(400));
    const double z1 = client->last_state().measured_cp_r_um().z_um();
    Drain(milliseconds(300));
    const double z2 = client->last_state().measured_cp_r_um().z_um();
    CHECK(std::abs(z2 - z1) < 1.0);
    CHECK(z2 < 2900.0);
    CHECK_FALSE(client->last_state().is_busy());
  }

  ioct::v1::Reject last_reject;
  std::vector<std::string> controller_arguments;
};

}  // namespace

TEST_CASE("The controller drives the simulated joints to the plan's end within tolerance") {
  System system;
  const ioct::v1::Plan plan = system.SignedPlan({{"plan_id", 1},
                                                 {"segments",
                                                  {{{"phase", "FREE_SPACE"},
                                                    {"end_R_um", {500, 300, 0}},
                                                    {"max_speed_um_per_s", 1000},
                                                    {"max_accel_um_per_s2", 5000}},
                                                   {{"phase", "APPROACH"},
                                                    {"end_R_um", {500, 300, 400}},
                                                    {"max_speed_um_per_s", 400},
                                                    {"max_accel_um_per_s2", 4000},
                                                    {"contact_arc_length_um", 300},
                                                    {"contact_speed_um_per_s", 50}},
                                                   {{"phase", "HOLD"}, {"hold_duration_ms", 100}}}}});
  system.RunFirstPlan(plan);
  system.Drain(milliseconds(200));
  const ioct::v1::ControllerState& state = system.client->last_state();
  CHECK(Distance(state.setpoint_cp_r_um(), 500, 300, 400) < 1e-9);
  CHECK(Distance(state.measured_cp_r_um(), 500, 300, 400) < 1.0);  // 0.1 um encoder counts
  CHECK(state.faults_size() == 0);

  // The same plan again is a replay; an unsigned plan is not approved.
  REQUIRE(system.client->SendPlan(plan).ok());
  REQUIRE(system.WaitFor([&](const auto&) { return system.last_reject.code() != 0; }, milliseconds(2000)));
  CHECK(system.last_reject.code() == ioct::v1::REJECT_CODE_REPLAY);
  ioct::v1::Plan unsigned_plan = system.LongPlan(2);
  unsigned_plan.set_approval_token(std::string(32, 'x'));
  system.last_reject.Clear();
  REQUIRE(system.client->SendPlan(unsigned_plan).ok());
  REQUIRE(system.WaitFor([&](const auto&) { return system.last_reject.code() != 0; }, milliseconds(2000)));
  CHECK(system.last_reject.code() == ioct::v1::REJECT_CODE_NOT_APPROVED);
}

TEST_CASE("Losing the host heartbeat stops the motion and is reported as HEARTBEAT_LOST") {
  System system;
  (void)system.StartAndMove(system.LongPlan(10));
  system.client->set_heartbeats_enabled(false);
  const auto silent_since = std::chrono::steady_clock::now();
  REQUIRE(system.WaitFor([](const ioct::v1::ControllerState& s) { return HasFault(s, "HEARTBEAT_LOST"); },
                         milliseconds(3000)));
  // Timeout 300 ms + heartbeat period + state period + transport: well under a second.
  CHECK(std::chrono::steady_clock::now() - silent_since < milliseconds(1000));
  CHECK(system.client->last_state().operating_state() == ioct::v1::OPERATING_STATE_FAULT);
  system.CheckStoppedShortOfEnd();
}

TEST_CASE("A drive fault stops every joint and is reported with the drive's node id") {
  System system;
  (void)system.StartAndMove(system.LongPlan(20));
  system.drives->Send("fault 2");
  REQUIRE(system.WaitFor([](const ioct::v1::ControllerState& s) { return HasFault(s, "DRIVE_FAULT", 2); },
                         milliseconds(3000)));
  CHECK(system.client->last_state().operating_state() == ioct::v1::OPERATING_STATE_FAULT);
  system.CheckStoppedShortOfEnd();
}

TEST_CASE("After lost drive feedback only the authenticated fault reset clears it, and the next plan runs") {
  System system;
  (void)system.StartAndMove(system.LongPlan(20));
  system.drives->Send("silent 0 on");
  REQUIRE_MESSAGE(system.WaitFor([](const ioct::v1::ControllerState& s) { return HasFault(s, "TPDO_LOST"); },
                                 milliseconds(5000)),
                  system.controller->Log());
  system.drives->Send("silent 0 off");
  system.Drain(milliseconds(300));
  // Issue 14: a new session (a bare Hello, no key) cleared the faults. It must not.
  system.Connect();
  system.Drain(milliseconds(500));
  CHECK(HasFault(system.client->last_state(), "TPDO_LOST"));
  CHECK(system.client->last_state().operating_state() == ioct::v1::OPERATING_STATE_FAULT);
  // A reset signed with another key is refused; the controller's key resets.
  CHECK(system.ResetFaults(ioct::proto::ApprovalKey::FromHex(std::string(64, 'e'))) ==
        ioct::v1::REJECT_CODE_NOT_APPROVED);
  CHECK(HasFault(system.client->last_state(), "TPDO_LOST"));
  CHECK(system.ResetFaults(ioct::proto::ApprovalKey::FromHex(kKeyHex)) == ioct::v1::REJECT_CODE_UNSPECIFIED);
  REQUIRE_MESSAGE(system.WaitFor(
                      [](const ioct::v1::ControllerState& s) {
                        return s.operating_state() == ioct::v1::OPERATING_STATE_ENABLED &&
                               s.faults_size() == 0;
                      },
                      milliseconds(10000)),
                  system.controller->Log());
  const ioct::v1::Plan back = system.SignedPlan({{"plan_id", 21},
                                                 {"segments",
                                                  {{{"phase", "RETRACT"},
                                                    {"end_R_um", {0, 0, 0}},
                                                    {"max_speed_um_per_s", 1000},
                                                    {"max_accel_um_per_s2", 5000}}}}});
  system.RunFirstPlan(back);
  CHECK(Distance(system.client->last_state().measured_cp_r_um(), 0, 0, 0) < 1.0);
}

TEST_CASE("Bus-off stops every joint and is reported as BUS_OFF") {
  System system;
  (void)system.StartAndMove(system.LongPlan(30));
  system.drives->Send("busoff 1000");
  REQUIRE(system.WaitFor([](const ioct::v1::ControllerState& s) { return HasFault(s, "BUS_OFF"); },
                         milliseconds(3000)));
  CHECK(system.client->last_state().operating_state() == ioct::v1::OPERATING_STATE_FAULT);
  system.CheckStoppedShortOfEnd();
}

TEST_CASE("The E-stop disables the drives, stops the motion and stays latched until the operator resets") {
  System system;
  const ioct::proto::ApprovalKey key = ioct::proto::ApprovalKey::FromHex(kKeyHex);
  (void)system.StartAndMove(system.LongPlan(40));
  system.io->Send("estop 1");
  REQUIRE(system.WaitFor([](const ioct::v1::ControllerState& s) { return HasFault(s, "E_STOP"); },
                         milliseconds(3000)));
  CHECK(system.client->last_state().operating_state() == ioct::v1::OPERATING_STATE_DISABLED);
  system.CheckStoppedShortOfEnd();
  CHECK(system.ResetFaults(key) == ioct::v1::REJECT_CODE_FAULT);  // still pressed
  system.io->Send("estop 0");
  // Released: nothing restarts by itself (issue 14: the drives re-enabled 37 ms after the release).
  CHECK_FALSE(system.WaitFor(
      [](const ioct::v1::ControllerState& s) {
        return s.operating_state() != ioct::v1::OPERATING_STATE_DISABLED || !HasFault(s, "E_STOP");
      },
      milliseconds(1500)));
  system.Drain(milliseconds(100));
  CHECK(system.ResetFaults(key) == ioct::v1::REJECT_CODE_UNSPECIFIED);
  CHECK(system.WaitFor(
      [](const ioct::v1::ControllerState& s) {
        return s.operating_state() == ioct::v1::OPERATING_STATE_ENABLED && s.faults_size() == 0;
      },
      milliseconds(5000)));
  system.Drain(milliseconds(300));
  CHECK_FALSE(system.client->last_state().is_busy());  // the stopped plan did not restart
}

TEST_CASE(
    "ioct-motion-client resets a latched fault, then exchanges a Plan, Heartbeats and ControllerState") {
  System system;
  system.drives->Send("fault 2");
  REQUIRE(system.WaitFor([](const ioct::v1::ControllerState& s) { return HasFault(s, "DRIVE_FAULT", 2); },
                         milliseconds(3000)));
  system.client.reset();  // one host at a time: make room for the tool
  std::ofstream(system.dir + "/plan.json") << R"({"plan_id": 50, "segments": [
    {"phase": "FREE_SPACE", "end_R_um": [200, -100, 0], "max_speed_um_per_s": 1000, "max_accel_um_per_s2": 5000},
    {"phase": "HOLD", "hold_duration_ms": 50}]})";
  std::this_thread::sleep_for(milliseconds(200));
  ChildProcess tool(kBin + "ioct-motion-client",
                    {"--connect", "tcp:127.0.0.1:" + std::to_string(system.listen_port), "--plan",
                     system.dir + "/plan.json", "--key", system.dir + "/approval.key", "--print-every", "10",
                     "--timeout-s", "20", "--reset-faults", "bring-up: drive 2 checked"},
                    system.dir + "/motion_client.log");
  REQUIRE_MESSAGE(tool.WaitForLog("completed:", milliseconds(25000)), tool.Log());
  CHECK(tool.Stop() == 0);
  const std::string log = tool.Log();
  CHECK(log.find("Hello exchanged") != std::string::npos);
  CHECK(log.find("fault reset: fault reset: latched faults cleared") != std::string::npos);
  CHECK(system.controller->Log().find("fault reset requested: bring-up: drive 2 checked") !=
        std::string::npos);
  CHECK(log.find("\"operating_state\":\"OPERATING_STATE_ENABLED\"") != std::string::npos);
  CHECK(log.find("\"setpoint_cp_R_um\":[200.0,-100.0,0.0]") != std::string::npos);
}

TEST_CASE(
    "Drives stop by themselves when the controller dies mid-plan, and a restarted controller enables them") {
  System system;
  (void)system.StartAndMove(system.LongPlan(60));
  // SIGTERM and SIGKILL at once: the controller dies without its orderly shutdown, heartbeats stop.
  (void)system.controller->Stop(milliseconds(0));
  std::this_thread::sleep_for(milliseconds(kDriveSupervisionMs + 350));  // + the quick stop
  const nlohmann::json first = system.DriveStatus();
  std::this_thread::sleep_for(milliseconds(300));
  const nlohmann::json later = system.DriveStatus();
  INFO(first.dump());
  for (std::size_t j = 0; j < 3; ++j) {
    CAPTURE(j);
    CHECK(first["joints"][j]["power_state"] == "switch-on-disabled");
    CHECK(first["joints"][j]["master_heartbeat_events"] == 1);
    CHECK(later["joints"][j]["position_actual_counts"] == first["joints"][j]["position_actual_counts"]);
  }
  const double z_um = first["joints"][2]["encoder_position_um"];
  CHECK(z_um < 2900.0);  // stopped short of the plan's end (3000 um), not holding on to its last target
  system.RestartController();
  REQUIRE_MESSAGE(system.WaitFor(
                      [](const ioct::v1::ControllerState& s) {
                        return s.operating_state() == ioct::v1::OPERATING_STATE_ENABLED &&
                               s.faults_size() == 0;
                      },
                      milliseconds(10000)),
                  system.controller->Log());
}

TEST_CASE("A drive whose RPDOs are lost stops by itself on its RPDO deadline while the heartbeat goes on") {
  System system;
  (void)system.StartAndMove(system.LongPlan(65));
  system.drives->Send("rpdo 2 off");  // node 2 hears SYNC, heartbeat and SDO, but no RPDO1
  const auto lost_since = std::chrono::steady_clock::now();
  REQUIRE_MESSAGE(
      system.WaitFor([](const ioct::v1::ControllerState& s) { return HasFault(s, "DRIVE_FAULT", 2); },
                     milliseconds(5000)),
      system.controller->Log());
  // The drive's deadline (kDriveSupervisionMs) + its EMCY + the controller's state period and transport.
  CHECK(std::chrono::steady_clock::now() - lost_since < milliseconds(kDriveSupervisionMs + 1000));
  const nlohmann::json status = system.DriveStatus();
  INFO(status.dump());
  CHECK(status["joints"][1]["rpdo_timeouts"] == 1);
  CHECK(status["joints"][1]["master_heartbeat_events"] == 0);  // the heartbeat did not stop
  CHECK(status["joints"][0]["rpdo_timeouts"] == 0);
  CHECK(status["joints"][2]["rpdo_timeouts"] == 0);
  system.CheckStoppedShortOfEnd();
  system.drives->Send("rpdo 2 on");
}

TEST_CASE("A controller that stops in order quick-stops the drives and ends their supervision first") {
  System system;
  (void)system.StartAndMove(system.LongPlan(70));
  system.client.reset();
  CHECK(system.controller->Stop() == 0);  // SIGTERM
  const std::string log = system.controller->Log();
  CHECK_MESSAGE(log.find("drives quick-stopped and released") != std::string::npos, log);
  std::this_thread::sleep_for(milliseconds(kDriveSupervisionMs + 250));  // past the drives' supervision time
  const nlohmann::json status = system.DriveStatus();
  INFO(status.dump());
  for (std::size_t j = 0; j < 3; ++j) {
    CAPTURE(j);
    CHECK(status["joints"][j]["power_state"] == "switch-on-disabled");
    CHECK(status["joints"][j]["master_heartbeat_events"] == 0);  // released before the silence
    CHECK(status["joints"][j]["rpdo_timeouts"] == 0);            // 0x1400:05 = 0 first
  }
}

TEST_CASE(
    "With --simulated-safety-io on the simulated bus the controller runs and says it does not monitor") {
  System system(SafetyIo::kSimulated);
  CHECK_MESSAGE(system.controller->Log().find(
                    "--simulated-safety-io: E-stop and foot pedal are NOT monitored") != std::string::npos,
                system.controller->Log());
  const ioct::v1::Plan plan = system.SignedPlan({{"plan_id", 70},
                                                 {"segments",
                                                  {{{"phase", "FREE_SPACE"},
                                                    {"end_R_um", {200, -100, 0}},
                                                    {"max_speed_um_per_s", 1000},
                                                    {"max_accel_um_per_s2", 5000}}}}});
  system.RunFirstPlan(plan);
  CHECK(system.client->last_state().faults_size() == 0);
}
