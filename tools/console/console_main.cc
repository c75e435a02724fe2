// ioct-console: the operator console (issue 7), OpenCV highgui. Shows the axial projection with the
// fitted needle line, the virtual B-scan through the needle with needle/ILM/RPE overlays, the virtual
// B-scan through the target, the planned t_A/t_B, the workflow state and the robot status. The surgeon
// clicks a target (projection: x, y; target B-scan: depth), presses p to plan, approves with a or the
// Modbus foot pedal (approval token bound to the plan id), r rejects, x aborts, q quits.
// It runs on the simulated microscope and robot of tools/demo; --script replays operator JSON
// (host/operator_script.h) and --screenshot-prefix saves the canvas after planning and after execution.
#include <modbus.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <opencv2/highgui.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <random>
#include <string>

#include "../demo/closed_loop.h"
#include "../demo/demo_setup.h"
#include "../demo/in_process_bench.h"
#include "console_view.h"
#include "ioct/hal/command_line.h"
#include "ioct/hal/libmodbus_port.h"
#include "ioct/host/allocator_tuning.h"
#include "ioct/host/correction_decision.h"
#include "ioct/host/operator_script.h"
#include "ioct/host/registration.h"
#include "ioct/sim/tissue_model.h"

namespace {

using ioct::host::WorkflowEvent;

constexpr const char* kUsage = R"(usage: ioct-console [options]
  --scene air|tissue        simulated scene (default tissue)
  --seed S                  scene and robot seed (default 3)
  --script FILE             operator JSON (targets, approvals) instead of mouse and keys
  --screenshot-prefix P     write P_plan.png and P_executed.png (the canvas shown)
  --pedal tcp:HOST:PORT     Modbus TCP foot pedal (e.g. ioct-modbus-sim); approves on a rising edge
  --pedal-input N           discrete input address of the pedal, 0..65535 (default 0)
  --no-window               draw without a window (for scripts without a display)
  --bscan-model M           FILE.onnx or 'classical' (default), as ioct-demo
  --tip-calibration N       volumes of the needle-tip offset calibration, 0..200, as ioct-demo (default 6)
  --threshold-um X          after a motion, an estimated tip-to-target error above X um asks for a
                            corrective step (default 5, as ioct-demo; host/correction_decision.h)
)";

struct Arguments {
  std::string scene = "tissue";
  std::uint64_t seed = 3;
  std::string script;
  std::string screenshot_prefix;
  std::optional<ioct::hal::ModbusEndpoint> pedal;  ///< tcp: only
  int pedal_input = 0;
  bool window = true;
  std::string bscan_model = "classical";
  int tip_calibration = 6;
  double threshold_um = 5.0;
};

struct Click {
  bool pending = false;
  cv::Point at;
};

void OnMouse(int event, int x, int y, int, void* data) {
  if (event != cv::EVENT_LBUTTONDOWN) return;
  auto* click = static_cast<Click*>(data);
  click->pending = true;
  click->at = {x, y};
}

// A Modbus TCP foot pedal polled for rising edges. Failures are reported once and the pedal ignored.
class Pedal {
 public:
  Pedal(const std::optional<ioct::hal::ModbusEndpoint>& endpoint, int input) : input_(input) {
    if (!endpoint) return;
    context_ = modbus_new_tcp(endpoint->host.c_str(), endpoint->port);
    if (context_ == nullptr || modbus_connect(context_) != 0) {
      std::fprintf(stderr, "ioct-console: foot pedal at %s not reachable (%s); keys only\n",
                   endpoint->ToString().c_str(), modbus_strerror(errno));
      Close();
    }
  }
  ~Pedal() { Close(); }
  bool Pressed() {
    if (context_ == nullptr) return false;
    std::uint8_t bit = 0;
    if (modbus_read_input_bits(context_, input_, 1, &bit) != 1) {
      std::fprintf(stderr, "ioct-console: foot pedal read failed (%s); keys only\n", modbus_strerror(errno));
      Close();
      return false;
    }
    const bool edge = bit != 0 && !last_;
    last_ = bit != 0;
    return edge;
  }

 private:
  void Close() {
    if (context_ != nullptr) {
      modbus_close(context_);
      modbus_free(context_);
    }
    context_ = nullptr;
  }
  modbus_t* context_ = nullptr;
  int input_;
  bool last_ = false;
};

}  // namespace

int main(int argc, char** argv) {
  if (const auto tuning = ioct::host::TuneAllocatorForLargeBuffers(); !tuning.applied)
    std::cerr << "ioct-console: warning: " << tuning.message << "\n";
  try {
    Arguments arguments;
    for (int i = 1; i < argc; ++i) {
      const std::string flag = argv[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) throw std::invalid_argument(flag + " needs a value");
        return argv[++i];
      };
      if (flag == "--scene")
        arguments.scene = value();
      else if (flag == "--seed")
        arguments.seed = ioct::hal::ParseUnsigned(flag, value());
      else if (flag == "--script")
        arguments.script = value();
      else if (flag == "--screenshot-prefix")
        arguments.screenshot_prefix = value();
      else if (flag == "--pedal") {
        const std::string text = value();
        try {
          arguments.pedal = ioct::hal::ParseModbusEndpoint(text);
        } catch (const std::invalid_argument& error) {
          throw std::invalid_argument("--pedal: " + std::string(error.what()));
        }
        if (arguments.pedal->kind != ioct::hal::ModbusEndpoint::Kind::kTcp)
          throw std::invalid_argument("--pedal: \"" + text + "\" is not accepted; accepted: tcp:HOST:PORT");
      } else if (flag == "--pedal-input")
        arguments.pedal_input = ioct::hal::ParseInt(flag, value(), 0, 65535);
      else if (flag == "--no-window")
        arguments.window = false;
      else if (flag == "--bscan-model")
        arguments.bscan_model = value();
      else if (flag == "--tip-calibration")
        arguments.tip_calibration = ioct::hal::ParseInt(flag, value(), 0, 200);
      else if (flag == "--threshold-um")
        arguments.threshold_um = ioct::hal::ParseNumber(flag, value(), 0.0, 1e6);
      else {
        std::cout << kUsage;
        return flag == "--help" ? 0 : 2;
      }
    }
    const bool tissue = ioct::sim::ParseSceneKind(arguments.scene) == ioct::sim::SceneKind::kTissue;
    ioct::sim::SceneParameters scene;
    scene.kind = tissue ? ioct::sim::SceneKind::kTissue : ioct::sim::SceneKind::kAir;
    scene.seed = arguments.seed;
    const auto key = ioct::proto::ApprovalKey::Generate();  // this session's, shared with the stand-in robot
    ioct::host::SegmenterOptions projection_network;
    projection_network.model_path = std::string(IOCT_HOST_MODELS_DIR) + "/projection.onnx";
    auto bscan_network = [&] { return ioct::demo::MakeBScanClasses(arguments.bscan_model); };
    ioct::demo::ClosedLoopOptions options;
    options.planner.refraction = {1.0, 1.38};
    options.safety.require_subretinal_target = tissue;
    ioct::demo::ClosedLoop loop(std::make_unique<ioct::host::NeedlePoseEstimator>(
                                    ioct::host::MakeSegmenter(projection_network), bscan_network()),
                                std::make_unique<ioct::host::LayerProbe>(bscan_network()), key, options);
    ioct::host::LayerProbe probe(bscan_network());
    if (arguments.tip_calibration > 0) {
      const auto calibration = loop.CalibrateTipOffset(arguments.tip_calibration, arguments.seed * 977 + 5);
      loop.set_tip_offset_N_um(calibration.mean_N_um);
      std::fprintf(stderr, "ioct-console: needle-tip offset (%.1f, %.1f, %.1f) um in N from %d volumes\n",
                   calibration.mean_N_um.x(), calibration.mean_N_um.y(), calibration.mean_N_um.z(),
                   calibration.volumes_used);
    }

    // The simulated robot with its hidden transform, as in ioct-demo.
    const ioct::sim::TissueModel model(scene);
    const Eigen::Vector3d start_V(1150.0, 900.0, model.UndeformedIlmUm(1150.0, 900.0) - 200.0);
    const Eigen::Vector3d p_R0(2000.0, -3000.0, 1500.0);
    Eigen::Isometry3d X_VR = Eigen::Isometry3d::Identity();
    X_VR.linear() = ioct::host::OnlineRotation_GR(0.1);
    X_VR.translation() = start_V - X_VR.linear() * p_R0;
    ioct::demo::SimulatedRobot robot(X_VR, {0.0, std::cos(0.4), -std::sin(0.4)}, key, {}, arguments.seed);
    robot.Home(p_R0);
    ioct::demo::InProcessBench bench(scene, &robot);

    std::vector<std::string> log;
    ioct::host::WorkflowStateMachine machine([&](const std::string& line) {
      log.push_back(line);
      std::fprintf(stderr, "%s\n", line.c_str());
    });
    ioct::host::NeedlePose pose;
    ioct::demo::StepTiming timing;
    auto acquire = [&]() {
      (void)machine.Handle(WorkflowEvent::kVolumeAcquired);
      const bool ok = loop.AcquireAndEstimate(&bench, &pose, &timing);
      (void)machine.Handle(ok ? WorkflowEvent::kPoseEstimated : WorkflowEvent::kPoseFailed, 0, pose.message);
      return ok;
    };
    (void)machine.Handle(WorkflowEvent::kStart);
    if (!acquire()) std::fprintf(stderr, "ioct-console: no needle pose: %s\n", pose.message.c_str());

    std::optional<ioct::host::OperatorAction> next_scripted;
    std::unique_ptr<ioct::host::ScriptedOperator> script;
    if (!arguments.script.empty()) {
      std::ifstream file(arguments.script);
      if (!file) throw std::invalid_argument("--script: cannot read " + arguments.script);
      script = std::make_unique<ioct::host::ScriptedOperator>(
          ioct::host::ParseOperatorScript(nlohmann::json::parse(file)));
    }
    Pedal pedal(arguments.pedal, arguments.pedal_input);
    ioct::console::ConsoleLayout layout;
    Click click;
    const std::string window = "ioct-console";
    if (arguments.window) {
      cv::namedWindow(window, cv::WINDOW_AUTOSIZE);
      cv::setMouseCallback(window, OnMouse, &click);
    }
    std::optional<Eigen::Vector3d> p_VT;
    std::optional<Eigen::Vector3d> p_VJ;
    ioct::host::LayerProfile target_layers;
    bool have_target_bscan = false;
    ioct::host::PlanningResult planned;
    ioct::host::LayerMap layers(15.0);
    std::string verdict_text = "no plan", robot_text = "robot idle";
    std::uint64_t next_plan_id = 1;
    cv::Mat canvas;

    auto set_target_xy = [&](const Eigen::Vector2d& xy, std::optional<double> z,
                             std::optional<double> above_rpe) {
      have_target_bscan = probe.Probe(loop.volume(), xy, pose.direction_V.head<2>(), &target_layers).ok;
      if (have_target_bscan) {
        (void)ioct::host::DropLayerSamplesOnNeedle(pose.p_VN_um, pose.direction_V,
                                                   loop.estimator().options().needle_layer_exclusion_um,
                                                   &target_layers, 30.0);  // as the demo's probe
      }
      ioct::host::LayerMap map(15.0);
      if (have_target_bscan) map.Add(target_layers);
      ioct::host::OperatorAction action;
      action.kind = ioct::host::OperatorAction::Kind::kTarget;
      action.target_xy_V_um = xy;
      action.target_z_V_um = z;
      action.above_rpe_um = above_rpe;
      if (!z && !above_rpe) action.target_z_V_um = pose.p_VN_um.z() + 200.0;
      p_VT = ioct::host::ResolveTarget(action, map, options.planner.refraction);
      if (!p_VT) p_VT = Eigen::Vector3d(xy.x(), xy.y(), pose.p_VN_um.z() + 200.0);
      p_VJ.reset();
      if (machine.state() == ioct::host::WorkflowState::kWaitForTarget) {
        (void)machine.Handle(WorkflowEvent::kTargetPicked, next_plan_id, "");
      }
    };
    auto plan = [&]() {
      if (!p_VT || !pose.ok()) return;
      if (machine.state() == ioct::host::WorkflowState::kWaitForApproval)
        (void)machine.Handle(WorkflowEvent::kRejected);
      if (machine.state() == ioct::host::WorkflowState::kWaitForTarget) {
        (void)machine.Handle(WorkflowEvent::kTargetPicked, next_plan_id, "");
      }
      layers = ioct::host::LayerMap(15.0);
      if (have_target_bscan) layers.Add(target_layers);
      if (pose.layers.column_count() > 0) layers.Add(pose.layers);
      const ioct::host::RefractionCorrection correction(layers, options.planner.refraction);
      ioct::host::PlanningRequest request;
      request.plan_id = next_plan_id++;
      request.needle = {pose.p_VN_um, pose.direction_V, 1.0};
      request.p_VT = *p_VT;
      request.layers = &layers;
      request.T_RG = Eigen::Affine3d(ioct::host::OnlineRegistration_RG(
                                         ioct::host::ThetaZFromNeedleDirection(pose.direction_V),
                                         correction.GeometricFromOptical(pose.p_VN_um), robot.measured_cp_R())
                                         .matrix());
      planned = ioct::host::PlanTrajectory(request, options.planner);
      const auto verdict = ioct::host::CheckPlanSafety(request, planned, options.planner, options.safety);
      verdict_text = "plan " + std::to_string(request.plan_id) + ": " + verdict.Summary();
      if (verdict.accepted()) {
        p_VJ = planned.p_VJ;
        (void)machine.Handle(WorkflowEvent::kPlanAccepted, request.plan_id, "");
      } else {
        (void)machine.Handle(WorkflowEvent::kPlanRefused, 0, verdict.Summary());
      }
    };
    auto approve = [&]() {
      if (machine.state() != ioct::host::WorkflowState::kWaitForApproval) return false;
      ioct::v1::Plan signed_plan = planned.plan;
      ioct::proto::SignPlan(&signed_plan, robot.ApprovalScopeFor(ioct::demo::kApprovalValidity), key);
      (void)machine.Handle(WorkflowEvent::kApproved, signed_plan.plan_id(), "token bound to plan");
      const auto executed = robot.Execute(signed_plan);
      robot_text = executed.ok ? "robot executed plan " + std::to_string(signed_plan.plan_id()) + " in " +
                                     std::to_string(executed.motion_time_s) + " s (simulated)"
                               : "robot refused: " + executed.message;
      (void)machine.Handle(executed.ok ? WorkflowEvent::kExecutionDone : WorkflowEvent::kExecutionFailed);
      if (executed.ok && loop.AcquireAndEstimate(&bench, &pose, &timing)) {
        const ioct::host::RefractionCorrection correction(layers, options.planner.refraction);
        ioct::host::CorrectionOptions correction_options;
        correction_options.threshold_um = arguments.threshold_um;
        const ioct::host::VerificationMeasurement measurement{
            .p_N = correction.GeometricFromOptical(pose.p_VN_um),
            .covariance_um2 = pose.tip_covariance_um2,
            .inside_retina = pose.summary.tip_inserted};
        const ioct::host::CorrectionDecision decision = ioct::host::DecideCorrection(
            measurement.p_N, measurement.covariance_um2, planned.p_GT, -1.0, correction_options, &measurement);
        robot_text += ", " + decision.message;
        (void)machine.Handle(decision.step() ? WorkflowEvent::kCorrectionNeeded : WorkflowEvent::kWithinTolerance,
                             decision.step() ? next_plan_id : 0, decision.message);
      }
      return executed.ok;
    };
    auto redraw = [&]() {
      ioct::console::ConsoleModel view;
      view.projection = loop.estimator().projection().image();
      view.geometry = loop.volume().geometry();
      view.pose = &pose;
      view.needle_bscan = &loop.estimator().virtual_bscan();
      view.needle_segmentation = &loop.estimator().bscan_output();
      view.target_bscan = have_target_bscan ? &probe.bscan() : nullptr;
      view.target_layers = have_target_bscan ? &target_layers : nullptr;
      view.p_VT = p_VT;
      view.p_VJ = p_VJ;
      view.status_lines = {std::string("state: ") + ioct::host::WorkflowStateName(machine.state()) +
                               "   plan " + std::to_string(machine.plan_id()),
                           pose.ok() ? "needle: tip (" + std::to_string(int(pose.p_VN_um.x())) + ", " +
                                           std::to_string(int(pose.p_VN_um.y())) + ", " +
                                           std::to_string(int(pose.p_VN_um.z())) + ") um optical, pose " +
                                           std::to_string(int(pose.timing.total_ms)) + " ms"
                                     : "needle: " + pose.message,
                           verdict_text, robot_text,
                           "keys: p plan, a approve (or foot pedal), r reject, x abort, q quit"};
      ioct::console::DrawConsole(view, layout, &canvas);
      if (arguments.window) cv::imshow(window, canvas);
    };
    auto screenshot = [&](const std::string& suffix) {
      if (arguments.screenshot_prefix.empty()) return;
      redraw();
      const std::string path = arguments.screenshot_prefix + suffix;
      if (cv::imwrite(path, canvas)) std::fprintf(stderr, "ioct-console: wrote %s\n", path.c_str());
    };

    for (bool running = true; running;) {
      redraw();
      const int key_code = arguments.window ? cv::waitKey(30) : -1;
      if (script) {
        auto action = script->Next();
        if (!action) break;
        using Kind = ioct::host::OperatorAction::Kind;
        if (action->kind == Kind::kTarget) {
          set_target_xy(action->target_xy_V_um, action->target_z_V_um, action->above_rpe_um);
          plan();
          screenshot("_plan.png");
        } else if (action->kind == Kind::kApprove) {
          approve();
          screenshot("_executed.png");
        } else if (action->kind == Kind::kReject) {
          (void)machine.Handle(WorkflowEvent::kRejected);
        } else {
          (void)machine.Handle(WorkflowEvent::kAbort, 0, action->reason);
        }
        continue;
      }
      if (click.pending) {
        click.pending = false;
        if (auto xy = ioct::console::ProjectionClickToV(layout, loop.volume().geometry(), click.at)) {
          set_target_xy(*xy, std::nullopt, tissue ? std::optional<double>(20.0) : std::nullopt);
        } else if (have_target_bscan) {
          if (auto p = ioct::console::TargetBScanClickToV(layout, probe.bscan(), click.at)) {
            set_target_xy(p->head<2>(), p->z(), std::nullopt);
          }
        }
      }
      switch (key_code) {
        case 'p':
          plan();
          break;
        case 'a':
          approve();
          break;
        case 'r':
          (void)machine.Handle(WorkflowEvent::kRejected);
          break;
        case 'x':
          (void)machine.Handle(WorkflowEvent::kAbort, 0, "operator pressed x");
          break;
        case 'q':
        case 27:
          running = false;
          break;
        default:
          break;
      }
      if (pedal.Pressed()) approve();
      if (arguments.window && cv::getWindowProperty(window, cv::WND_PROP_VISIBLE) < 1) running = false;
    }
    return 0;
  } catch (const std::exception& error) {
    std::fprintf(stderr, "ioct-console: %s\n", error.what());
    return 2;
  }
}
