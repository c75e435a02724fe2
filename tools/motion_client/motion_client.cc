#include "motion_client.h"

#include <stdexcept>

#include "ioct/proto/fault_reset.h"
#include "ioct/proto/frame_codec.h"
#include "ioct/proto/motion_validation.h"
#include "ioct/proto/protocol_version.h"

namespace ioct::tools {
namespace {

ioct::v1::Point3Um Point(const nlohmann::json& value, const std::string& key) {
  if (!value.is_array() || value.size() != 3 || !value[0].is_number() || !value[1].is_number() ||
      !value[2].is_number()) {
    throw std::invalid_argument("PlanFromJson: " + key + " must be an array of 3 numbers (um)");
  }
  ioct::v1::Point3Um p;
  p.set_x_um(value[0].get<double>());
  p.set_y_um(value[1].get<double>());
  p.set_z_um(value[2].get<double>());
  return p;
}

}  // namespace

proto::LinkResult<MotionClient> MotionClient::Connect(const proto::Endpoint& endpoint,
                                                      std::chrono::milliseconds timeout,
                                                      std::chrono::milliseconds heartbeat_period) {
  proto::LinkResult<proto::Connection> connected =
      proto::Connection::Connect(endpoint, proto::kMaxMotionMessageBytes, timeout);
  if (!connected.ok()) return connected.status();
  ioct::v1::HostToController hello;
  hello.mutable_hello()->set_protocol_version(proto::kProtocolVersion);
  hello.mutable_hello()->set_role(ioct::v1::ROLE_HOST);
  hello.mutable_hello()->set_name("ioct-motion-client");
  if (proto::LinkStatus sent = connected.value().Send(hello, timeout); !sent.ok()) return sent;
  ioct::v1::ControllerToHost answer;
  if (proto::LinkStatus received = connected.value().Receive(&answer, timeout); !received.ok())
    return received;
  if (answer.has_reject()) {
    return proto::LinkStatus(proto::LinkCode::kProtocol,
                             "controller refused: " + ioct::v1::RejectCode_Name(answer.reject().code()) +
                                 ": " + answer.reject().message());
  }
  if (!answer.has_hello())
    return proto::LinkStatus(proto::LinkCode::kProtocol, "controller did not send Hello first");
  if (proto::LinkStatus valid = proto::ValidateHello(answer.hello(), ioct::v1::ROLE_CONTROLLER); !valid.ok())
    return valid;
  return MotionClient(std::move(connected.value()), heartbeat_period);
}

proto::LinkStatus MotionClient::SendPlan(const ioct::v1::Plan& plan) {
  ioct::v1::HostToController message;
  *message.mutable_plan() = plan;
  return connection_.Send(message);
}

proto::LinkStatus MotionClient::SendAbort(const std::string& reason) {
  ioct::v1::HostToController message;
  message.mutable_abort()->set_reason(reason);
  return connection_.Send(message);
}

proto::LinkStatus MotionClient::SendFaultReset(const proto::ApprovalKey& key, const std::string& reason) {
  if (!has_state_) return {proto::LinkCode::kProtocol, "no ControllerState yet: no fault reset challenge"};
  ioct::v1::HostToController message;
  *message.mutable_fault_reset() = proto::SignFaultReset(last_state_.fault_reset_challenge(), key, reason);
  return connection_.Send(message);
}

proto::LinkStatus MotionClient::SendDueHeartbeat() {
  if (!heartbeats_enabled_) return proto::LinkStatus::Ok();
  ioct::v1::HostToController message;
  if (!heartbeats_.Due(std::chrono::steady_clock::now(), message.mutable_heartbeat()))
    return proto::LinkStatus::Ok();
  return connection_.Send(message);
}

proto::LinkStatus MotionClient::Receive(ioct::v1::ControllerToHost* message,
                                        std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    if (proto::LinkStatus sent = SendDueHeartbeat(); !sent.ok()) return sent;
    const auto now = std::chrono::steady_clock::now();
    const auto slice = std::min<std::chrono::milliseconds>(
        std::chrono::milliseconds(5), std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now));
    proto::LinkStatus received = connection_.Receive(message, std::max(slice, std::chrono::milliseconds(0)));
    if (received.ok()) {
      if (message->has_state()) {
        last_state_ = message->state();
        has_state_ = true;
      }
      return received;
    }
    if (received.code() != proto::LinkCode::kTimeout) return received;
    if (std::chrono::steady_clock::now() >= deadline) return received;
  }
}

ioct::v1::Plan PlanFromJson(const nlohmann::json& json, const ioct::v1::Point3Um& current_R_um) {
  if (!json.is_object() || !json.contains("segments") || !json.at("segments").is_array()) {
    throw std::invalid_argument("PlanFromJson: expected an object with a \"segments\" array");
  }
  ioct::v1::Plan plan;
  plan.set_plan_id(json.value("plan_id", std::uint64_t{1}));
  ioct::v1::Point3Um previous = current_R_um;
  std::uint32_t sequence = 0;
  for (const nlohmann::json& item : json.at("segments")) {
    ioct::v1::TrajectorySegment* segment = plan.add_segments();
    segment->set_sequence_number(++sequence);
    const std::string phase_name = "PHASE_" + item.value("phase", std::string("FREE_SPACE"));
    ioct::v1::Phase phase;
    if (!ioct::v1::Phase_Parse(phase_name, &phase) || phase == ioct::v1::PHASE_UNSPECIFIED) {
      throw std::invalid_argument("PlanFromJson: segment " + std::to_string(sequence) + ": phase '" +
                                  item.value("phase", std::string()) +
                                  "'; accepted FREE_SPACE, APPROACH, INSERTION, RETRACT, HOLD");
    }
    segment->set_phase(phase);
    *segment->mutable_start_r_um() =
        item.contains("start_R_um") ? Point(item.at("start_R_um"), "start_R_um") : previous;
    *segment->mutable_end_r_um() =
        item.contains("end_R_um") ? Point(item.at("end_R_um"), "end_R_um") : segment->start_r_um();
    segment->set_max_speed_um_per_s(item.value("max_speed_um_per_s", 0.0));
    segment->set_max_accel_um_per_s2(item.value("max_accel_um_per_s2", 0.0));
    segment->set_contact_arc_length_um(item.value("contact_arc_length_um", -1.0));
    segment->set_contact_speed_um_per_s(item.value("contact_speed_um_per_s", 0.0));
    segment->set_hold_duration_ms(item.value("hold_duration_ms", 0u));
    previous = segment->end_r_um();
  }
  if (json.contains("target_R_um"))
    *plan.mutable_target_r_um() = Point(json.at("target_R_um"), "target_R_um");
  return plan;
}

}  // namespace ioct::tools
