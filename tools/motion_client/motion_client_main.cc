// ioct-motion-client: a host-side client of ioct-controller (issue 2's loopback demonstration and a
// bring-up tool). Connects, exchanges Hello, signs and sends a JSON-described Plan, streams Heartbeats
// and prints the ControllerState stream until the plan completes, is rejected, or stops on a fault.
//   ioct-motion-client --connect tcp:127.0.0.1:PORT --plan plan.json --key approval.key
// Exit status: 0 completed, 3 rejected, 4 stopped before its end (fault, E-stop, abort), 5 timeout,
// 1 link or input error, 2 usage.

#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "ioct/hal/command_line.h"
#include "motion_client.h"

namespace {

constexpr const char* kUsage =
    R"(usage: ioct-motion-client --connect ENDPOINT --plan FILE --key FILE [options]
  --connect ENDPOINT            the controller: tcp:HOST:PORT or unix:PATH
  --plan FILE                   JSON plan (docs/controller.md, "Motion client"); the first segment
                                starts at the controller's current setpoint unless start_R_um is given
  --key FILE                    hex approval key shared with the controller (signs the plan)
  --heartbeat-ms N              heartbeat period, 1..10000 (default 20)
  --timeout-s S                 give up after S seconds, 0..1e6 (default 60)
  --stop-heartbeats-after-s S   stop sending heartbeats S seconds after the plan was sent (tests)
  --abort-after-s S             send Abort S seconds after the plan was sent
  --reset-faults TEXT           first send the operator's fault reset, signed with --key (TEXT goes to
                                the controller's log), and wait until ENABLED without faults; exit 3
                                when the controller refuses it (docs/safety.md, "Latching and reset")
  --print-every N               print every Nth ControllerState (default 5; 0: none)
)";

[[noreturn]] void Usage(const std::string& error) {
  std::cerr << "ioct-motion-client: " << error << "\n\n" << kUsage;
  std::exit(2);
}

std::string StateLine(const ioct::v1::ControllerState& s) {
  nlohmann::json line{
      {"operating_state", ioct::v1::OperatingState_Name(s.operating_state())},
      {"is_busy", s.is_busy()},
      {"active_plan_id", s.active_plan_id()},
      {"segment", s.active_segment_sequence_number()},
      {"phase", ioct::v1::Phase_Name(s.active_phase())},
      {"setpoint_cp_R_um",
       {s.setpoint_cp_r_um().x_um(), s.setpoint_cp_r_um().y_um(), s.setpoint_cp_r_um().z_um()}},
      {"measured_cp_R_um",
       {s.measured_cp_r_um().x_um(), s.measured_cp_r_um().y_um(), s.measured_cp_r_um().z_um()}},
      {"following_error_um", s.following_error_um()},
      {"contact_detected", s.contact_detected()},
      {"plans_completed", s.plans_completed()}};
  for (const ioct::v1::Fault& fault : s.faults())
    line["faults"].push_back(fault.code() + ": " + fault.message());
  return line.dump();
}

}  // namespace

int main(int argc, char** argv) {
  std::string connect, plan_path, key_path, reset_reason;
  double heartbeat_ms = 20, timeout_s = 60, stop_heartbeats_s = -1, abort_s = -1, print_every = 5;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string flag = argv[i];
      if (flag == "--help" || flag == "-h") {
        std::cout << kUsage;
        return 0;
      }
      if (i + 1 >= argc) Usage(flag + " needs a value (or is unknown)");
      const std::string value = argv[++i];
      if (flag == "--connect")
        connect = value;
      else if (flag == "--plan")
        plan_path = value;
      else if (flag == "--key")
        key_path = value;
      else if (flag == "--heartbeat-ms")
        heartbeat_ms = ioct::hal::ParseNumber(flag, value, 1, 10000);
      else if (flag == "--timeout-s")
        timeout_s = ioct::hal::ParseNumber(flag, value, 0, 1e6);
      else if (flag == "--stop-heartbeats-after-s")
        stop_heartbeats_s = ioct::hal::ParseNumber(flag, value, 0, 1e6);
      else if (flag == "--abort-after-s")
        abort_s = ioct::hal::ParseNumber(flag, value, 0, 1e6);
      else if (flag == "--reset-faults")
        reset_reason = value;
      else if (flag == "--print-every")
        print_every = static_cast<double>(ioct::hal::ParseInteger(flag, value, 0, 1000000));
      else
        Usage("unknown option " + flag);
    }
  } catch (const ioct::hal::CommandLineError& error) {
    Usage(error.what());
  }
  if (connect.empty() || plan_path.empty() || key_path.empty())
    Usage("--connect, --plan and --key are required");
  try {
    const ioct::proto::ApprovalKey key = ioct::proto::ApprovalKey::FromFile(key_path);
    std::ifstream plan_file(plan_path);
    if (!plan_file) throw std::runtime_error("cannot read " + plan_path);
    const nlohmann::json plan_json = nlohmann::json::parse(plan_file);
    auto endpoint = ioct::proto::Endpoint::Parse(connect);
    if (!endpoint.ok()) Usage("--connect: " + endpoint.status().ToString());
    auto connected =
        ioct::tools::MotionClient::Connect(endpoint.value(), std::chrono::milliseconds(3000),
                                           std::chrono::milliseconds(static_cast<int>(heartbeat_ms)));
    if (!connected.ok()) {
      std::cerr << "ioct-motion-client: " << connected.status().ToString() << "\n";
      return 1;
    }
    ioct::tools::MotionClient& client = connected.value();
    std::cout << "connected to " << connect << " (Hello exchanged)\n";
    ioct::v1::ControllerToHost message;
    const auto start = std::chrono::steady_clock::now();
    auto elapsed_s = [&] {
      return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    };
    while (!client.has_state()) {
      if (auto status = client.Receive(&message, std::chrono::milliseconds(100));
          !status.ok() && status.code() != ioct::proto::LinkCode::kTimeout) {
        std::cerr << "ioct-motion-client: " << status.ToString() << "\n";
        return 1;
      }
      if (elapsed_s() > timeout_s) return 5;
    }
    if (!reset_reason.empty()) {
      const std::uint64_t challenge = client.last_state().fault_reset_challenge();
      if (auto sent = client.SendFaultReset(key, reset_reason); !sent.ok()) {
        std::cerr << "ioct-motion-client: sending the fault reset: " << sent.ToString() << "\n";
        return 1;
      }
      bool acknowledged = false, ready = false;
      while (!ready && elapsed_s() < timeout_s) {
        const ioct::proto::LinkStatus status = client.Receive(&message, std::chrono::milliseconds(50));
        if (status.code() == ioct::proto::LinkCode::kTimeout) continue;
        if (!status.ok()) {
          std::cerr << "ioct-motion-client: " << status.ToString() << "\n";
          return 1;
        }
        if (message.has_reject() && message.reject().fault_reset_challenge() == challenge) {
          std::cout << "REJECT " << ioct::v1::RejectCode_Name(message.reject().code()) << ": "
                    << message.reject().message() << "\n";
          return 3;
        }
        if (message.has_ack() && message.ack().fault_reset_challenge() == challenge) {
          acknowledged = true;
          std::cout << "fault reset: " << message.ack().message() << "\n";
        }
        ready = acknowledged && message.has_state() && message.state().faults_size() == 0 &&
                message.state().operating_state() == ioct::v1::OPERATING_STATE_ENABLED;
      }
      if (!ready) return 5;
    }
    ioct::v1::Plan plan = ioct::tools::PlanFromJson(plan_json, client.last_state().setpoint_cp_r_um());
    // Signed for this controller start (its approval_nonce), valid for 10 s on its clock.
    ioct::proto::SignPlan(&plan, ioct::proto::ScopeFromState(client.last_state(), std::chrono::seconds(10)), key);
    const std::uint64_t completed_before = client.last_state().plans_completed();
    if (auto sent = client.SendPlan(plan); !sent.ok()) {
      std::cerr << "ioct-motion-client: sending the plan: " << sent.ToString() << "\n";
      return 1;
    }
    std::cout << "plan " << plan.plan_id() << " sent (" << plan.segments_size() << " segments, signed)\n";
    const auto sent_at = std::chrono::steady_clock::now();
    auto since_sent_s = [&] {
      return std::chrono::duration<double>(std::chrono::steady_clock::now() - sent_at).count();
    };
    bool started = false, aborted = false;
    long states = 0;
    while (elapsed_s() < timeout_s) {
      if (stop_heartbeats_s >= 0 && since_sent_s() >= stop_heartbeats_s) client.set_heartbeats_enabled(false);
      if (abort_s >= 0 && !aborted && since_sent_s() >= abort_s) {
        aborted = true;
        (void)client.SendAbort("ioct-motion-client --abort-after-s");
      }
      const ioct::proto::LinkStatus status = client.Receive(&message, std::chrono::milliseconds(50));
      if (status.code() == ioct::proto::LinkCode::kTimeout) continue;
      if (!status.ok()) {
        std::cerr << "ioct-motion-client: " << status.ToString() << "\n";
        return 1;
      }
      if (message.has_reject()) {
        std::cout << "REJECT " << ioct::v1::RejectCode_Name(message.reject().code()) << ": "
                  << message.reject().message() << "\n";
        if (message.reject().plan_id() == plan.plan_id()) return 3;
        continue;
      }
      if (!message.has_state()) continue;
      const ioct::v1::ControllerState& state = message.state();
      if (print_every > 0 && states++ % static_cast<long>(print_every) == 0)
        std::cout << StateLine(state) << "\n";
      if (state.active_plan_id() == plan.plan_id()) started = true;
      if (state.plans_completed() > completed_before && !state.is_busy()) {
        std::cout << "completed: " << StateLine(state) << "\n";
        return 0;
      }
      if (started && !state.is_busy()) {
        std::cout << "stopped before the end: " << StateLine(state) << "\n";
        return 4;
      }
    }
    std::cout << "timeout after " << timeout_s << " s\n";
    return 5;
  } catch (const std::exception& error) {
    std::cerr << "ioct-motion-client: " << error.what() << "\n";
    return 1;
  }
}
