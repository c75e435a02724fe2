#include "ioct/host/service/igtl_navigation_publisher.h"

#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <thread>

#include "igtl_test_client.h"
#include "ioct/host/refraction.h"
#include "ioct/host/service/igtl_volume_image.h"

namespace ioct::host::service::igtl {
namespace {

using ioct::host::WorkflowState;
using testing::TestClient;

// An open-sky eye as the demo's: air above a flat ILM at optical z = 1000 um, tissue (n = 1.38) below.
ioct::host::LayerMap FlatRetina() {
  ioct::host::LayerMap layers(1000.0);
  ioct::host::LayerProfile profile;
  profile.origin_V_um = {0.0, 1000.0};
  profile.direction_V = {1.0, 0.0};
  profile.column_spacing_um = 10.0;
  profile.ilm_depth_um.assign(301, 1000.0);
  profile.rpe_depth_um.assign(301, 1300.0);
  layers.Add(profile);
  return layers;
}

Eigen::Affine3d SomeRegistration_RG() {
  Eigen::Affine3d T_RG = Eigen::Affine3d::Identity();
  T_RG.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                  Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T_RG.translation() = Eigen::Vector3d(5000.0, -2000.0, 700.0);
  return T_RG;
}

ioct::v1::TrajectorySegment Segment(const Eigen::Affine3d& T_RG, const Eigen::Vector3d& start_G,
                                    const Eigen::Vector3d& end_G, ioct::v1::Phase phase) {
  ioct::v1::TrajectorySegment segment;
  segment.set_phase(phase);
  *segment.mutable_start_r_um() = ioct::host::ToPoint3Um(T_RG * start_G);
  *segment.mutable_end_r_um() = ioct::host::ToPoint3Um(T_RG * end_G);
  return segment;
}

// A two-part plan N -> J -> T in G, expressed in R, and a HOLD at T (a zero-length segment).
struct PlanCase {
  ioct::host::LayerMap layers = FlatRetina();
  ioct::host::RefractionOptions refraction{1.0, 1.38};
  Eigen::Vector3d p_VN{1000.0, 1000.0, 600.0};   // above the ILM: V = G
  Eigen::Vector3d p_VT{1400.0, 1000.0, 1200.0};  // 200 um optical below the ILM
  Eigen::Vector3d p_GT = Eigen::Vector3d::Zero();
  ioct::host::PlanningRequest request;
  ioct::v1::Plan plan;
  PlanCase() {
    const ioct::host::RefractionCorrection correction(layers, refraction);
    p_GT = correction.GeometricFromOptical(p_VT);
    const Eigen::Vector3d p_GJ(1200.0, 1000.0, 600.0);
    request.plan_id = 5;
    request.p_VT = p_VT;
    request.layers = &layers;
    request.T_RG = SomeRegistration_RG();
    plan.set_plan_id(5);
    *plan.add_segments() = Segment(request.T_RG, p_VN, p_GJ, ioct::v1::PHASE_FREE_SPACE);
    *plan.add_segments() = Segment(request.T_RG, p_GJ, p_GT, ioct::v1::PHASE_INSERTION);
    *plan.add_segments() = Segment(request.T_RG, p_GT, p_GT, ioct::v1::PHASE_HOLD);
  }
};

TEST_CASE(
    "PlanPathInVolume maps a plan in R back through its registration and refraction to the target in V") {
  const PlanCase c;
  const PlanBasis basis{c.request, c.refraction};
  const std::vector<Eigen::Vector3d> path = PlanPathInVolume(c.plan, basis);
  REQUIRE(path.size() >= 3);
  CHECK((path.front() - c.p_VN).norm() < 1e-6);  // above the ILM optical = geometric
  CHECK((path.back() - c.p_VT).norm() < 1e-6);   // the optical target, not the geometric one
  CHECK((c.p_GT - c.p_VT).norm() > 50.0);        // (which lies 200 * (1 - 1 / 1.38) um higher)
  for (std::size_t n = 1; n < path.size(); ++n) {
    CHECK((path[n] - path[n - 1]).norm() > 0.0);                             // the HOLD adds no point
    CHECK((path[n] - path[n - 1]).norm() <= 1.38 * kPlanPathStepUm + 1e-6);  // sampled, not just the ends
  }
  // Below the ILM (optical z 1000) each point lies deeper in V than in G; above it they agree.
  const ioct::host::RefractionCorrection correction(c.layers, c.refraction);
  int in_tissue = 0;
  for (const Eigen::Vector3d& p_V : path) {
    const double z_G = correction.GeometricFromOptical(p_V).z();
    if (p_V.z() > 1000.0 + 1e-6) {
      ++in_tissue;
      CHECK(z_G < p_V.z() - 1e-3);
    } else {
      CHECK(std::abs(z_G - p_V.z()) < 1e-6);
    }
  }
  CHECK(in_tissue >= 5);
}

TEST_CASE("PlanPathInVolume without layers is the plan in G: V = G") {
  PlanCase c;
  c.request.layers = nullptr;
  const std::vector<Eigen::Vector3d> path = PlanPathInVolume(c.plan, PlanBasis{c.request, c.refraction});
  REQUIRE(!path.empty());
  CHECK((path.back() - c.p_GT).norm() < 1e-6);
  CHECK(PlanPathInVolume(ioct::v1::Plan{}, PlanBasis{c.request, c.refraction}).empty());
}

// The session's devices as a test sees them: a microscope of small volumes and an operator that picks a
// fixed target and approves; each records what it was called with.
class CountingMicroscope final : public MicroscopeSource {
 public:
  bool Acquire(ioct::host::Volume* volume, ioct::host::AxialProjection*, std::string* why) override {
    ++calls;
    if (calls > 2) {
      *why = "stopped";
      return false;
    }
    ioct::host::VolumeGeometry g;
    g.ascan_count = 12;
    g.bscan_count = 5;
    g.samples_per_ascan = 20;
    volume->Reset(g, ioct::host::SampleType::kUint8);
    volume->u8()[7] = static_cast<std::uint8_t>(calls);
    return true;
  }
  int calls = 0;
};

class RecordingOperator final : public OperatorLink {
 public:
  TargetDecision PickTarget(const TargetView& view) override {
    picked_from = view.pose.p_VN_um;
    return {TargetDecision::Kind::kTarget, target, ""};
  }
  OperatorDecision Decide(const PlanPreview& preview) override {
    decided = preview.plan.plan_id();
    return {OperatorDecision::Kind::kApprove, preview.plan.plan_id(), ""};
  }
  std::optional<std::string> AbortRequested(WorkflowState state) override {
    states.push_back(state);
    return std::nullopt;
  }
  Eigen::Vector3d target{1400.0, 1000.0, 1200.0};
  Eigen::Vector3d picked_from = Eigen::Vector3d::Constant(-1.0);
  std::uint64_t decided = 0;
  std::vector<WorkflowState> states;
};

std::string TextOf(const testing::Message& message) {
  std::string text, why;
  REQUIRE(UnpackString(message.body, &text, &why));
  return text;
}

TEST_CASE(
    "The publishing decorators pass every call on and send the volume, pose, target, plan, registration, "
    "verdict, workflow states and the end") {
  IgtlBridgeOptions options;
  options.server.endpoint = "tcp:127.0.0.1:0";
  IgtlBridge bridge(options, {}, {});
  TestClient client(bridge.endpoint());
  for (int n = 0; n < 300 && bridge.server().client_count() == 0; ++n)  // accepted: it gets every message
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  REQUIRE(bridge.server().client_count() == 1);
  IgtlNavigationPublisher publisher(&bridge);
  CountingMicroscope microscope;
  RecordingOperator surgeon;
  IgtlPublishingMicroscope shown_microscope(microscope, publisher);
  IgtlPublishingOperatorLink shown_surgeon(surgeon, publisher);

  // As a navigation calls them.
  CHECK(!shown_surgeon.AbortRequested(WorkflowState::kIdle));
  CHECK(!shown_surgeon.AbortRequested(WorkflowState::kAcquire));
  ioct::host::Volume volume;
  std::string why;
  REQUIRE(shown_microscope.Acquire(&volume, nullptr, &why));
  CHECK(volume.u8()[7] == 1);  // the decorated source's volume, unchanged
  CHECK(!shown_surgeon.AbortRequested(WorkflowState::kEstimate));
  CHECK(!shown_surgeon.AbortRequested(WorkflowState::kWaitForTarget));
  ioct::host::NeedlePose pose;
  pose.code = ioct::host::PoseCode::kOk;
  pose.p_VN_um = {1000.0, 1000.0, 600.0};
  pose.theta_z_rad = 0.2;
  pose.theta_y_rad = 0.4;
  const TargetDecision decision = shown_surgeon.PickTarget(TargetView{pose, volume});
  CHECK(decision.kind == TargetDecision::Kind::kTarget);
  CHECK(decision.p_VT_um == surgeon.target);
  CHECK(surgeon.picked_from == pose.p_VN_um);
  CHECK(!shown_surgeon.AbortRequested(WorkflowState::kPlan));
  CHECK(!shown_surgeon.AbortRequested(WorkflowState::kWaitForApproval));
  const PlanCase c;
  const PlanBasis basis{c.request, c.refraction};
  const ioct::host::SafetyVerdict verdict;
  const OperatorDecision approval =
      shown_surgeon.Decide(PlanPreview{c.plan, verdict, PlanStage::kPlan, &basis});
  CHECK(approval.kind == OperatorDecision::Kind::kApprove);
  CHECK(surgeon.decided == 5);
  CHECK(surgeon.states.size() == 6);
  CHECK(microscope.calls == 1);
  NavigationRecord record;
  record.ok = false;
  record.failure = "execution: stopped";
  publisher.Finish(record);
  CHECK(bridge.Drain(std::chrono::seconds(3)));

  // What a client got: the IMAGE of the volume, and the pose with the same timestamp.
  const auto image = client.ReceiveFrom("IMAGE", "Volume");
  REQUIRE(image);
  CHECK(image->body.size() == kImageHeaderBytes + 12 * 5 * 20);
  CHECK(image->body[kImageHeaderBytes + 7] == 1);
  const auto tip = client.ReceiveFrom("TRANSFORM", "NeedleTipToVolume");
  REQUIRE(tip);
  CHECK(tip->header.timestamp == image->header.timestamp);
  Eigen::Matrix4d X_SN;
  REQUIRE(UnpackTransform(tip->body, &X_SN, &why));
  CHECK((X_SN.topRightCorner<3, 1>() - SlicerFromVolumeMm(pose.p_VN_um)).norm() < 1e-6);
  const auto pose_status = client.ReceiveFrom("STATUS", "NeedlePose");
  REQUIRE(pose_status);
  // The target: cleared at the start, then the one picked.
  auto target = client.ReceiveFrom("POINT", "Target");
  REQUIRE(target);
  std::vector<PointElement> points;
  REQUIRE(UnpackPoints(target->body, &points, &why));
  CHECK(points.empty());
  target = client.ReceiveFrom("POINT", "Target");
  REQUIRE(target);
  REQUIRE(UnpackPoints(target->body, &points, &why));
  REQUIRE(points.size() == 1);
  CHECK((points[0].p_ras_mm - SlicerFromVolumeMm(surgeon.target)).norm() < 1e-6);
  // The plan: an empty one at the start, then the path, ending at the target (float32 of mm: < 0.001 um).
  auto plan = client.ReceiveFrom("POLYDATA", "Plan");
  REQUIRE(plan);
  CHECK(plan->body == std::vector<std::uint8_t>(kPolyDataHeaderBytes, 0));
  plan = client.ReceiveFrom("POLYDATA", "Plan");
  REQUIRE(plan);
  const std::vector<Eigen::Vector3d> path = PlanPathInVolume(c.plan, basis);
  PolyData expected;
  for (const auto& p_V : path) expected.points_ras_mm.push_back(SlicerFromVolumeMm(p_V));
  expected.lines.emplace_back();
  for (std::uint32_t n = 0; n < path.size(); ++n) expected.lines[0].push_back(n);
  CHECK(plan->body == PackPolyData(expected));
  CHECK((path.back() - c.p_VT).norm() < 1e-6);
  const auto robot = client.ReceiveFrom("TRANSFORM", "RobotToVolume");
  REQUIRE(robot);
  Eigen::Matrix4d X_SR;
  REQUIRE(UnpackTransform(robot->body, &X_SR, &why));
  // A robot point of the plan's end (mm) lands on the target's geometric point in S.
  const Eigen::Vector3d p_R_end_mm = ioct::host::FromPoint3Um(c.plan.segments(1).end_r_um()) / 1000.0;
  CHECK(((X_SR * p_R_end_mm.homogeneous()).head<3>() - SlicerFromVolumeMm(c.p_GT)).norm() < 1e-5);
  const auto safety = client.ReceiveFrom("STRING", "SafetyVerdict");
  REQUIRE(safety);
  CHECK(TextOf(*safety) == "plan 5 (plan): accepted");
  // The workflow states in order, the end included.
  std::vector<std::string> states;
  while (auto state = client.ReceiveFrom("STRING", "WorkflowState", std::chrono::milliseconds(300)))
    states.push_back(TextOf(*state));
  CHECK(states == std::vector<std::string>{"idle", "acquire", "estimate", "wait_for_target", "plan",
                                           "wait_for_approval", "aborted"});
  const auto result = client.ReceiveFrom("STRING", "NavigationResult");
  REQUIRE(result);
  CHECK(TextOf(*result) == "aborted: execution: stopped");
  CHECK(publisher.volumes_published() == 1);
}

TEST_CASE("IgtlNavigationPublisher answers a command from 3D Slicer with REFUSED") {
  IgtlBridgeOptions options;
  options.server.endpoint = "tcp:127.0.0.1:0";
  IgtlBridge bridge(options, {}, {});
  TestClient client(bridge.endpoint());
  IgtlNavigationPublisher publisher(&bridge);
  PointElement target;
  target.name = "Target";
  target.p_ras_mm = {-1.0, 1.0, -1.0};
  client.Send(*MakeMessage("POINT", "Target", 0, PackPoints({target})));
  std::optional<testing::Message> reply;
  for (int attempt = 0; attempt < 100 && !reply; ++attempt) {
    publisher.PublishWorkflowState(WorkflowState::kWaitForTarget);
    reply = client.ReceiveFrom("STATUS", "CommandReply", std::chrono::milliseconds(30));
  }
  REQUIRE(reply);
  Status status;
  std::string why;
  REQUIRE(UnpackStatus(reply->body, &status, &why));
  CHECK(status.code == static_cast<std::uint16_t>(StatusCode::kNotReady));
  CHECK(status.error_name == "REFUSED");
}

}  // namespace
}  // namespace ioct::host::service::igtl
