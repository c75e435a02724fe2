#pragma once
// Fake devices of the host service for its tests: a robot that moves its tip exactly where a plan ends
// (encoders = truth) and checks each plan's approval token, a microscope that renders the synthetic needle
// volume of tests/host with the tip where that robot put it, and an operator with a fixed target and a
// list of decisions that can abort in any state. Air everywhere (refraction index 1): optical = geometric.

#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "ioct/host/needle_pose.h"
#include "ioct/host/registration.h"
#include "ioct/host/service/devices.h"
#include "ioct/host/service/operator_link.h"
#include "ioct/host/trajectory_planner.h"
#include "ioct/proto/approval_token.h"
#include "synthetic_needle_volume.h"

namespace ioct::host::service::testing {

// The needle of the fakes: theta_z, theta_y as the synthetic volume's; the robot's axes per the online
// registration (robot z up, anti-parallel to the A-scans).
inline constexpr double kThetaZ = 0.3;
inline constexpr double kThetaY = 0.25;

// Pose of R in V: the robot's start p_R = (2000, -3000, 1500) um at `start_V`.
inline Eigen::Isometry3d FakeX_VR(const Eigen::Vector3d& start_V) {
  Eigen::Isometry3d X_VR = Eigen::Isometry3d::Identity();
  X_VR.linear() = ioct::host::OnlineRotation_GR(kThetaZ);
  X_VR.translation() = start_V - X_VR.linear() * Eigen::Vector3d(2000.0, -3000.0, 1500.0);
  return X_VR;
}

class FakeRobot final : public RobotLink {
 public:
  FakeRobot(const ioct::proto::ApprovalKey& key, const Eigen::Isometry3d& X_VR)
      : key_(key), X_VR_(X_VR), p_R_(2000.0, -3000.0, 1500.0) {}

  Eigen::Vector3d MeasuredTip_R() override { return p_R_; }
  ioct::proto::ApprovalScope ApprovalScopeFor(std::chrono::nanoseconds validity) override {
    return {kNonce, 1'000'000'000 + validity.count()};
  }
  ExecutionResult Execute(const ioct::v1::Plan& plan) override {
    received.push_back(plan);
    ExecutionResult result;
    if (const auto verified = ioct::proto::VerifyApprovalToken(plan, key_); !verified.ok()) {
      result.message = "rejected: " + verified.ToString();
      return result;
    }
    if (plan.approval_nonce() != kNonce) {
      result.message = "rejected: approved for another controller start";
      return result;
    }
    if (executed_ids.contains(plan.plan_id())) {
      result.message = "rejected: plan id " + std::to_string(plan.plan_id()) + " replayed";
      return result;
    }
    executed_ids[plan.plan_id()] = true;
    if (fail_execution_at && *fail_execution_at == executed) {
      result.message = fail_message;
      result.may_be_moving = fail_may_be_moving;
      ++executed;
      return result;
    }
    ++executed;
    p_R_ = ioct::host::FromPoint3Um(plan.segments(plan.segments_size() - 1).end_r_um());
    result.ok = true;
    result.motion_time_s = 0.01;
    return result;
  }
  AbortStatus Abort(const std::string& reason) override {
    aborts.push_back(reason);
    return {.sent = true, .message = ""};
  }

  Eigen::Vector3d TrueTip_V() const { return X_VR_ * p_R_; }

  static constexpr std::uint64_t kNonce = 77;
  std::vector<ioct::v1::Plan> received;  // every plan sent, accepted or not
  std::map<std::uint64_t, bool> executed_ids;
  int executed = 0;  // plans accepted (and run, or failed by request)
  std::vector<std::string> aborts;
  std::optional<int> fail_execution_at;  // the n-th accepted plan (0-based) fails
  std::string fail_message = "controller: timeout: no end of motion within 120000 ms";
  bool fail_may_be_moving = true;

 private:
  ioct::proto::ApprovalKey key_;
  Eigen::Isometry3d X_VR_;
  Eigen::Vector3d p_R_;
};

class FakeMicroscope final : public MicroscopeSource {
 public:
  explicit FakeMicroscope(const FakeRobot* robot) : robot_(robot) {}
  bool Acquire(ioct::host::Volume* volume, ioct::host::AxialProjection* projection,
               std::string* why) override {
    ++acquired;
    if (no_volume) {
      *why = "the microscope stopped";
      return false;
    }
    *projection = ioct::host::AxialProjection();
    ioct::host::testing::RenderSyntheticNeedle({.p_VN_um = robot_->TrueTip_V(),
                                                .theta_z_rad = kThetaZ,
                                                .theta_y_rad = kThetaY,
                                                .with_needle = with_needle},
                                               volume);
    return true;
  }
  int acquired = 0;
  bool no_volume = false;
  bool with_needle = true;

 private:
  const FakeRobot* robot_;
};

// Decisions of the fake surgeon. Approve with id 0 approves whichever plan is shown.
inline OperatorDecision Approve(std::uint64_t plan_id = 0) {
  return {.kind = OperatorDecision::Kind::kApprove, .plan_id = plan_id, .reason = ""};
}
inline OperatorDecision Reject(const std::string& reason = "") {
  return {.kind = OperatorDecision::Kind::kReject, .plan_id = 0, .reason = reason};
}
inline OperatorDecision AbortWith(const std::string& reason) {
  return {.kind = OperatorDecision::Kind::kAbort, .plan_id = 0, .reason = reason};
}

// The surgeon: picks `target_V`, answers each preview with the next decision (approve when none are left),
// and asks for an abort the first time the session enters `abort_in`.
class FakeOperator final : public OperatorLink {
 public:
  explicit FakeOperator(const Eigen::Vector3d& target_V) : target_V_(target_V) {}
  TargetDecision PickTarget(const TargetView& view) override {
    ++targets_asked;
    CHECK(view.pose.ok());
    if (abort_at_target)
      return {.kind = TargetDecision::Kind::kAbort,
              .p_VT_um = Eigen::Vector3d::Zero(),
              .reason = "surgeon at the target pick"};
    return {.kind = TargetDecision::Kind::kTarget, .p_VT_um = target_V_, .reason = ""};
  }
  OperatorDecision Decide(const PlanPreview& preview) override {
    stages.push_back(preview.stage);
    previews.push_back(preview.plan);
    CHECK(preview.verdict.accepted());
    CHECK(preview.plan.approval_token().empty());  // shown unsigned
    OperatorDecision decision = Approve(preview.plan.plan_id());
    if (!decisions.empty()) {
      decision = decisions.front();
      decisions.pop_front();
      if (decision.kind == OperatorDecision::Kind::kApprove && decision.plan_id == 0)
        decision.plan_id = preview.plan.plan_id();
    }
    return decision;
  }
  std::optional<std::string> AbortRequested(ioct::host::WorkflowState state) override {
    states_seen.push_back(state);
    if (abort_in && *abort_in == state) {
      abort_in.reset();
      return std::string("surgeon in ") + ioct::host::WorkflowStateName(state);
    }
    return std::nullopt;
  }

  std::deque<OperatorDecision> decisions;
  std::optional<ioct::host::WorkflowState> abort_in;
  bool abort_at_target = false;
  int targets_asked = 0;
  std::vector<PlanStage> stages;
  std::vector<ioct::v1::Plan> previews;
  std::vector<ioct::host::WorkflowState> states_seen;

 private:
  Eigen::Vector3d target_V_;
};

}  // namespace ioct::host::service::testing
