#include "simulated_robot.h"

#include <chrono>
#include <cmath>
#include <stdexcept>

#include "ioct/host/trajectory_planner.h"
#include "ioct/proto/motion_validation.h"

namespace ioct::demo {

namespace {

// Duration of a rest-to-rest trapezoidal (or triangular) profile over `length` um.
double ProfileTime(double length, double speed, double accel) {
  if (length <= 0.0) return 0.0;
  if (length >= speed * speed / accel) return length / speed + speed / accel;
  return 2.0 * std::sqrt(length / accel);
}

std::int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

constexpr std::chrono::seconds kMaxValidity{60};  // the controller's default max_approval_validity_ms

}  // namespace

void SimulatedRobotOptions::Validate() const {
  if (!std::isfinite(error_mean_um) || error_mean_um < 0.0 || error_mean_um > 100.0) {
    throw std::invalid_argument("SimulatedRobotOptions: error_mean_um = " + std::to_string(error_mean_um) +
                                "; expected [0, 100]");
  }
  if (!std::isfinite(error_sd_um) || error_sd_um < 0.0 || error_sd_um > 100.0) {
    throw std::invalid_argument("SimulatedRobotOptions: error_sd_um = " + std::to_string(error_sd_um) +
                                "; expected [0, 100]");
  }
}

SimulatedRobot::SimulatedRobot(const Eigen::Isometry3d& X_VR, const Eigen::Vector3d& needle_direction_R,
                               const ioct::proto::ApprovalKey& key, const SimulatedRobotOptions& options,
                               std::uint64_t seed)
    : X_VR_(X_VR),
      needle_direction_R_(needle_direction_R.normalized()),
      key_(key),
      options_(options),
      rng_(seed),
      nonce_(ioct::proto::DrawNonce()) {
  options_.Validate();
}

Eigen::Vector3d SimulatedRobot::Error() {
  std::normal_distribution<double> gaussian(0.0, 1.0);
  Eigen::Vector3d direction(gaussian(rng_), gaussian(rng_), gaussian(rng_));
  direction.normalize();
  std::normal_distribution<double> magnitude(options_.error_mean_um, options_.error_sd_um);
  return std::abs(magnitude(rng_)) * direction;
}

void SimulatedRobot::Home(const Eigen::Vector3d& p_RN) {
  commanded_R_ = p_RN;
  true_R_ = p_RN;
}

void SimulatedRobot::MoveTo(const Eigen::Vector3d& p_RN) {
  commanded_R_ = p_RN;
  true_R_ = p_RN + Error();
}

ioct::proto::ApprovalScope SimulatedRobot::ApprovalScopeFor(std::chrono::nanoseconds validity) const {
  return {nonce_, NowNs() + validity.count()};
}

ioct::host::service::AbortStatus SimulatedRobot::Abort(const std::string& reason) {
  ++aborts_;
  last_abort_reason_ = reason;
  return {.sent = true, .message = ""};
}

ExecutionResult SimulatedRobot::Execute(const ioct::v1::Plan& plan) {
  ExecutionResult result;
  if (const auto valid = ioct::proto::ValidatePlan(plan); !valid.ok()) {
    result.message = "invalid plan: " + valid.ToString();
    return result;
  }
  if (const auto approved = ioct::proto::VerifyApprovalToken(plan, key_); !approved.ok()) {
    result.message = "not approved: " + approved.ToString();
    return result;
  }
  if (const auto scoped = ioct::proto::CheckApprovalScope(plan, nonce_, NowNs(), kMaxValidity,
                                                          "the controller's default max_approval_validity_ms");
      !scoped.ok()) {
    result.message = (scoped.code() == ioct::proto::LinkCode::kProtocol ? "replay: " : "not approved: ") +
                     scoped.message();
    return result;
  }
  if (executed_plans_.count(plan.plan_id()) != 0) {
    result.message = "replay: plan " + std::to_string(plan.plan_id()) + " was already executed";
    return result;
  }
  const Eigen::Vector3d start = ioct::host::FromPoint3Um(plan.segments(0).start_r_um());
  if ((start - commanded_R_).norm() > 1.0) {
    result.message = "plan starts " + std::to_string((start - commanded_R_).norm()) +
                     " um away from the commanded position; expected <= 1 um";
    return result;
  }
  executed_plans_.insert(plan.plan_id());
  for (const auto& segment : plan.segments()) {
    const double length =
        (ioct::host::FromPoint3Um(segment.end_r_um()) - ioct::host::FromPoint3Um(segment.start_r_um()))
            .norm();
    const double contact = segment.contact_arc_length_um();
    if (contact >= 0.0) {
      result.motion_time_s +=
          ProfileTime(contact, segment.max_speed_um_per_s(), segment.max_accel_um_per_s2()) +
          ProfileTime(length - contact, segment.contact_speed_um_per_s(), segment.max_accel_um_per_s2());
    } else {
      result.motion_time_s +=
          ProfileTime(length, segment.max_speed_um_per_s(), segment.max_accel_um_per_s2());
    }
  }
  MoveTo(ioct::host::FromPoint3Um(plan.segments(plan.segments_size() - 1).end_r_um()));
  result.ok = true;
  return result;
}

}  // namespace ioct::demo
