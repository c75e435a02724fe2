// ioct-demo: the closed-loop simulated subretinal injection (issue 7). Starts the drive simulator, the
// Modbus simulator, the motion controller and, per scene, the simulated microscope as separate processes
// (process_bench.h), acts as the host service (pose, planning, the scripted surgeon's approvals), runs the
// paper's three experiments in simulation and prints their table: robot accuracy (each axis ~500 um, ten
// times), navigations in air, insertions near the RPE in tissue; with and without one corrective step.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <numeric>
#include <optional>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "closed_loop.h"
#include "error_plot.h"
#include "ioct/hal/command_line.h"
#include "ioct/host/allocator_tuning.h"
#include "ioct/host/registration.h"
#include "ioct/host/service/hostd_config.h"
#include "ioct/host/service/igtl_bridge.h"
#include "ioct/host/service/igtl_navigation_publisher.h"
#include "ioct/proto/connection.h"
#include "ioct/sim/tissue_model.h"
#include "process_bench.h"

namespace {

using ioct::demo::TrialRecord;

constexpr const char* kUsage = R"(usage: ioct-demo [options]
  --trials N        trials per experiment (default 10)
  --seed S          seed of scenes, targets, robot errors (default 1)
  --json FILE       per-trial records (scene, error_um, error_after_correction_um, timing_ms, ...)
  --plot FILE       PNG of the error distributions (default ioct-demo-errors.png)
  --experiments L   comma-separated subset of accuracy,air,tissue (default all)
  --threshold-um X  corrective step when the estimated error is above X (default 5) and the verification
                    agrees with the robot's motion (host/correction_decision.h)
  --volumes-at-rest N  volumes fused into one tip estimate at each stop and at verification (default 3;
                    1..9)
  --fault-retries N  a navigation stopped by a controller fault (latched; reset by the operator, signed)
                    runs again on the same eye up to N times (default 1; 0..3); every attempt is
                    in the JSON, the retried ones with "retried": true
  --single-plan     execute t_A and t_B as one plan, as in the paper (default: stop at J after t_A and
                    again before contact, re-acquire, and plan the rest again from the tip measured there)
  --no-stop-before-contact  stop at J only
  --no-odometry     verify with the tip estimated after the motion only (default: fused, by their
                    covariances, with the last stop's estimate carried forward by the robot's motion)
  --no-tip-fit      the networks' tip only, without the 3-D tip fit of the volume (host/needle_tip_fit.h);
                    its fallback covariance (40 um per axis) exceeds the planner's uncertainty limit, so
                    every plan is refused (uncertain-tip): for comparing poses, not for navigating
  --bscan-model M   B-scan classes from FILE.onnx (the trained network) or 'classical' (the intensity
                    classifier, host/intensity_bscan_classifier.h; default)
  --tip-calibration N  a needle-tip offset calibration on N simulated scenes with known tips before the
                    trials (default 0 = none). It reads the simulator's truth, like a phantom of known
                    geometry: for research only; the loop itself reads no truth
  --run-dir DIR     configurations, truth file and the processes' logs (default ioct-demo-run)
  --render-threads T  threads of the simulated microscope (default 1; the host and controller share the
                    machine)
  --igtl tcp:HOST:PORT  show the navigations in 3D Slicer: serve OpenIGTLink there (port 0: any free port,
                    printed) with each volume, pose, target, plan, registration, workflow state and safety
                    verdict (docs/slicer.md); the simulator's truth is never sent
  --verbose         print every workflow transition
)";

struct Arguments {
  int trials = 10;
  std::uint64_t seed = 1;
  std::string json;
  std::string plot = "ioct-demo-errors.png";
  std::string experiments = "accuracy,air,tissue";
  double threshold_um = 5.0;
  bool staged = true;
  bool stop_before_contact = true;
  bool fuse_odometry = true;
  bool tip_fit = true;
  int volumes_at_rest = 3;
  int fault_retries = 1;
  std::string bscan_model = "classical";
  int tip_calibration = 0;
  std::string run_dir = "ioct-demo-run";
  int render_threads = 1;
  bool verbose = false;
  std::string igtl;  // empty: no OpenIGTLink
};

Arguments Parse(int argc, char** argv) {
  Arguments arguments;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(flag + " needs a value");
      return argv[++i];
    };
    auto integer = [&](int low, int high) { return ioct::hal::ParseInt(flag, value(), low, high); };
    if (flag == "--help" || flag == "-h") {
      std::cout << kUsage;
      std::exit(0);
    } else if (flag == "--trials") {
      arguments.trials = integer(1, 1000);
    } else if (flag == "--seed") {
      arguments.seed = ioct::hal::ParseUnsigned(flag, value());
    } else if (flag == "--json") {
      arguments.json = value();
    } else if (flag == "--plot") {
      arguments.plot = value();
    } else if (flag == "--experiments") {
      arguments.experiments = value();
    } else if (flag == "--threshold-um") {
      arguments.threshold_um = ioct::hal::ParseNumber(flag, value(), 0.0, 1e6);
    } else if (flag == "--bscan-model") {
      arguments.bscan_model = value();
    } else if (flag == "--tip-calibration") {
      arguments.tip_calibration = integer(0, 200);
    } else if (flag == "--run-dir") {
      arguments.run_dir = value();
    } else if (flag == "--render-threads") {
      arguments.render_threads = integer(1, 64);
    } else if (flag == "--volumes-at-rest") {
      arguments.volumes_at_rest = integer(1, 9);
    } else if (flag == "--fault-retries") {
      arguments.fault_retries = integer(0, 3);
    } else if (flag == "--no-odometry") {
      arguments.fuse_odometry = false;
    } else if (flag == "--no-tip-fit") {
      arguments.tip_fit = false;
    } else if (flag == "--no-stop-before-contact") {
      arguments.stop_before_contact = false;
    } else if (flag == "--single-plan") {
      arguments.staged = false;
    } else if (flag == "--igtl") {
      arguments.igtl = value();
      const auto endpoint = ioct::proto::Endpoint::Parse(arguments.igtl);
      if (!endpoint.ok() || endpoint.value().kind != ioct::proto::Endpoint::Kind::kTcp)
        throw std::invalid_argument("--igtl " + arguments.igtl + ": expected tcp:HOST:PORT");
    } else if (flag == "--verbose") {
      arguments.verbose = true;
    } else {
      throw std::invalid_argument("unknown option " + flag + "\n" + kUsage);
    }
  }
  return arguments;
}

struct Stats {
  double mean = 0.0, sd = 0.0;
  std::size_t count = 0;
};

Stats Of(const std::vector<double>& values) {
  Stats s;
  s.count = values.size();
  if (values.empty()) return s;
  s.mean = std::accumulate(values.begin(), values.end(), 0.0) / values.size();
  double variance = 0.0;
  for (double v : values) variance += (v - s.mean) * (v - s.mean);
  s.sd = values.size() > 1 ? std::sqrt(variance / (values.size() - 1)) : 0.0;
  return s;
}

std::string Show(const Stats& s) {
  char text[64];
  if (s.count == 0) return "-";
  std::snprintf(text, sizeof(text), "%6.1f +- %5.1f", s.mean, s.sd);
  return text;
}

ioct::sim::SceneParameters MakeScene(ioct::sim::SceneKind kind, std::uint64_t seed) {
  ioct::sim::SceneParameters scene;
  scene.kind = kind;
  scene.seed = seed;
  scene.vitreous.present = false;  // open sky: air above the retina, as the paper's ex-vivo eyes
  scene.retina.present = true;
  return scene;
}

// The hidden robot-to-volume transform: robot Z anti-parallel to the A-scans and Y along the needle
// (the paper's assumption), mis-aligned by a small random rotation the online registration cannot see.
Eigen::Isometry3d HiddenX_VR(double theta_z, const Eigen::Vector3d& p_V0, const Eigen::Vector3d& p_R0,
                             std::mt19937_64* rng) {
  std::normal_distribution<double> gaussian(0.0, 1.0);
  const Eigen::Vector3d axis = Eigen::Vector3d(gaussian(*rng), gaussian(*rng), gaussian(*rng)).normalized();
  Eigen::Isometry3d X_VR = Eigen::Isometry3d::Identity();
  X_VR.linear() = ioct::host::OnlineRotation_GR(theta_z) * Eigen::AngleAxisd(0.004, axis).toRotationMatrix();
  X_VR.translation() = p_V0 - X_VR.linear() * p_R0;
  return X_VR;
}

// The first pose's stages, named as ioct-host estimate names them; the total is timing_ms.pose.
nlohmann::json PoseStagesJson(const ioct::host::PoseTiming& timing) {
  nlohmann::json stages = nlohmann::json::object();
  for (const auto& [stage, ms] : timing.Named()) {
    if (std::string_view(stage) != "total") stages[stage] = ms;
  }
  return stages;
}

nlohmann::json ToJson(const TrialRecord& r) {
  auto number_or_null = [](double v) { return v < 0.0 ? nlohmann::json(nullptr) : nlohmann::json(v); };
  return {{"experiment", r.experiment},
          {"scene", r.scene},
          {"trial", r.trial},
          {"attempt", r.attempt},
          {"retried", r.retried},
          {"seed", r.seed},
          {"ok", r.ok},
          {"failure", r.failure},
          {"error_um", number_or_null(r.error_um)},
          {"error_after_correction_um", number_or_null(r.error_after_correction_um)},
          {"estimated_error_um", number_or_null(r.estimated_error_um)},
          {"correction_verdict", r.correction_verdict},
          {"correction_significance_chi2", number_or_null(r.correction_significance_chi2)},
          {"correction_measurement_chi2", number_or_null(r.correction_measurement_chi2)},
          {"verify_tip_inserted", r.verify_tip_inserted},
          {"correction_consistency_chi2", number_or_null(r.correction_consistency_chi2)},
          {"verify_tip_error_um", number_or_null(r.verify_tip_error_um)},
          {"target_error_um", number_or_null(r.target_error_um)},
          {"verify_tip_sigma_um", number_or_null(r.verify_tip_sigma_um)},
          {"corrected", r.corrected},
          {"replanned", r.replanned},
          {"replanned_before_contact", r.replanned_before_contact},
          {"target_true_V_um", {r.target_true_V_um.x(), r.target_true_V_um.y(), r.target_true_V_um.z()}},
          {"tip_true_V_um", {r.tip_true_V_um.x(), r.tip_true_V_um.y(), r.tip_true_V_um.z()}},
          {"timing_ms",
           {{"pose", r.timing.pose_ms},
            {"planning", r.timing.planning_ms},
            {"execution", r.timing.execution_ms},
            {"verify", r.timing.verify_ms},
            {"replan", r.timing.replan_ms},
            {"acquire", r.timing.acquire_ms},
            {"pose_stages", PoseStagesJson(r.timing.pose_stages)},
            {"planning_parts",
             {{"layers", r.timing.planning_layers_ms},
              {"plan", r.timing.planning_plan_ms},
              {"safety", r.timing.planning_safety_ms}}}}},
          {"workflow", r.log}};
}

}  // namespace

int main(int argc, char** argv) {
  if (const auto tuning = ioct::host::TuneAllocatorForLargeBuffers(); !tuning.applied)
    std::cerr << "ioct-demo: warning: " << tuning.message << "\n";
  try {
    const Arguments arguments = Parse(argc, argv);
    std::mt19937_64 rng(arguments.seed);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    auto uniform = [&](double low, double high) { return low + (high - low) * unit(rng); };
    const auto key = ioct::proto::ApprovalKey::Generate();  // this run's: host and controller share it

    // 3D Slicer (--igtl): the bridge serves from before the bench starts, so a client can connect first.
    std::unique_ptr<ioct::host::service::igtl::IgtlBridge> igtl_bridge;
    std::unique_ptr<ioct::host::service::igtl::IgtlNavigationPublisher> igtl;
    if (!arguments.igtl.empty()) {
      ioct::host::service::igtl::IgtlBridgeOptions igtl_options;
      igtl_options.server.endpoint = arguments.igtl;
      // A client that takes no byte for this long with data waiting is dropped. The demo shares its machine
      // with the simulators and the controller (and in CI with other builds): a Slicer or test client on
      // the same loaded cores can go seconds without being scheduled, so more patience than ioct-hostd's.
      igtl_options.server.stall_timeout = std::chrono::seconds(10);
      igtl_bridge = std::make_unique<ioct::host::service::igtl::IgtlBridge>(
          igtl_options, [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); },
          std::function<void()>{});
      igtl = std::make_unique<ioct::host::service::igtl::IgtlNavigationPublisher>(igtl_bridge.get());
      std::printf("OpenIGTLink (3D Slicer) listening on %s\n", igtl_bridge->endpoint().c_str());
      std::fflush(stdout);
    }

    Eigen::Vector3d tip_offset_N_um = Eigen::Vector3d::Zero();
    std::uint64_t next_plan_id = 1;  // unique over the controller session: it refuses replays
    // The service's construction of the networks and the navigation's options (hostd_config.h), as
    // ioct-hostd builds them from its config.
    ioct::host::service::ModelsConfig models;
    models.projection_model = std::string(IOCT_HOST_MODELS_DIR) + "/projection.onnx";
    models.bscan_model = arguments.bscan_model;
    models.fit_tip_in_volume = arguments.tip_fit;
    ioct::host::service::NavigationConfig navigation;
    navigation.refraction = {1.0, 1.38};  // open sky: air above the ILM, tissue below
    navigation.correction_threshold_um = arguments.threshold_um;
    navigation.staged = arguments.staged;
    navigation.stop_before_contact = arguments.stop_before_contact;
    navigation.fuse_odometry = arguments.fuse_odometry;
    navigation.volumes_at_rest = arguments.volumes_at_rest;
    auto make_loop = [&](bool tissue) {
      navigation.require_subretinal_target = tissue;
      ioct::demo::ClosedLoop loop(models.MakePoseEstimator(), models.MakeLayerProbe(), key,
                                  navigation.Options(tip_offset_N_um));
      loop.set_next_plan_id(next_plan_id);
      loop.set_igtl(igtl.get());
      return loop;
    };
    if (arguments.tip_calibration > 0) {
      auto loop = make_loop(false);
      const auto calibration = loop.CalibrateTipOffset(arguments.tip_calibration, arguments.seed * 977 + 5);
      tip_offset_N_um = calibration.mean_N_um;
      std::printf(
          "needle-tip offset calibration: %d volumes used, %d rejected; offset in N (%.1f, %.1f, %.1f) um, "
          "sd (%.1f, %.1f, %.1f) um\n",
          calibration.volumes_used, calibration.volumes_rejected, tip_offset_N_um.x(), tip_offset_N_um.y(),
          tip_offset_N_um.z(), calibration.sd_N_um.x(), calibration.sd_N_um.y(), calibration.sd_N_um.z());
    }
    const Eigen::Vector3d needle_direction_R(0.0, std::cos(0.4), -std::sin(0.4));
    ioct::demo::ProcessBenchOptions bench_options;
    bench_options.bin_dir = ioct::demo::ExecutableDirectory();
    bench_options.run_dir = arguments.run_dir;
    bench_options.seed = arguments.seed;
    bench_options.render_threads = arguments.render_threads;
    std::printf("starting ioct-drive-sim, ioct-modbus-sim and ioct-controller (logs in %s/)\n",
                arguments.run_dir.c_str());
    std::fflush(stdout);
    ioct::demo::ProcessBench bench(bench_options, key);
    std::printf("controller enabled the drives; the microscope (ioct-sim microscope) starts per scene\n");
    std::fflush(stdout);
    // The eye is placed under the needle wherever the robot is: X_VR puts the robot's true tip at start_V.
    auto mount_at = [&](double theta_z, const Eigen::Vector3d& start_V) {
      ioct::sim::NeedleMount mount;
      mount.X_VR = HiddenX_VR(theta_z, start_V, bench.TrueTip_R(), &rng);
      mount.needle_direction_R = needle_direction_R;
      return mount;
    };
    // Moves the robot through `waypoints` with a plan the scripted operator approves (jogs, retraction)
    // through the loop's Approver.
    auto move = [&](ioct::demo::ClosedLoop* loop, ioct::v1::Phase phase,
                    const std::vector<Eigen::Vector3d>& waypoints) {
      return loop->Move(&bench, phase, waypoints,
                        phase == ioct::v1::PHASE_RETRACT ? ioct::host::service::PlanStage::kRetract
                                                         : ioct::host::service::PlanStage::kJog);
    };

    // A fault latched by the controller (e.g. drive feedback lost on an overloaded machine) is acknowledged
    // by the operator (the authenticated fault reset) before the robot moves again; a navigation it stopped
    // is recorded as failed and run again on the same eye, up to --fault-retries times.
    int faults_acknowledged = 0;
    int attempts_retried = 0;
    auto acknowledge = [&]() {
      const std::string faults = bench.AcknowledgeFaults();
      if (faults.empty()) return false;
      ++faults_acknowledged;
      std::fprintf(stderr, "operator acknowledged the controller fault (%s); drives enabled again\n",
                   faults.c_str());
      return true;
    };
    std::vector<TrialRecord> records;
    nlohmann::json accuracy_json = nlohmann::json::array();
    std::vector<double> accuracy_measured[3], accuracy_true[3];
    const bool run_accuracy = arguments.experiments.find("accuracy") != std::string::npos;
    const bool run_air = arguments.experiments.find("air") != std::string::npos;
    const bool run_tissue = arguments.experiments.find("tissue") != std::string::npos;

    if (run_accuracy) {
      // 1. Robot accuracy: each axis moved 500 um back and forth, displacement measured in the volumes.
      auto loop = make_loop(false);
      auto scene = MakeScene(ioct::sim::SceneKind::kAir, arguments.seed * 7 + 1);
      const ioct::sim::TissueModel model(scene);
      const Eigen::Vector3d start_V(1250.0, 1000.0, model.UndeformedIlmUm(1250.0, 1000.0) - 350.0);
      bench.ShowScene(scene, mount_at(uniform(-0.2, 0.2), start_V));
      ioct::host::NeedlePose before;
      ioct::host::NeedlePose after;
      ioct::demo::StepTiming timing;
      for (int axis = 0; axis < 3; ++axis) {
        bool have_before = loop.AcquireAndEstimate(&bench, &before, &timing);
        for (int n = 0; n < arguments.trials; ++n) {
          const double sign = n % 2 == 0 ? 1.0 : -1.0;
          const Eigen::Vector3d commanded_delta = sign * 500.0 * Eigen::Vector3d::Unit(axis);
          acknowledge();
          const Eigen::Vector3d true_before = bench.TrueTip_R();
          const auto moved =
              move(&loop, ioct::v1::PHASE_FREE_SPACE, {bench.MeasuredTip_R() + commanded_delta});
          nlohmann::json entry = {{"axis", std::string(1, "xyz"[axis])}, {"trial", n}};
          if (!moved.ok) {
            entry["failure"] = "jog: " + moved.message;
            accuracy_json.push_back(entry);
            std::fprintf(stderr, "accuracy: jog failed: %s\n", moved.message.c_str());
            have_before = false;
            continue;
          }
          const Eigen::Vector3d true_delta = bench.TrueTip_R() - true_before;
          const bool have_after = loop.AcquireAndEstimate(&bench, &after, &timing);
          entry["true_error_um"] = (true_delta - commanded_delta).norm();
          accuracy_true[axis].push_back((true_delta - commanded_delta).norm());
          if (have_before && have_after) {
            // Air: optical = geometric. Volume displacement to R by the online registration.
            const Eigen::Matrix3d R_RG =
                ioct::host::OnlineRotation_GR(ioct::host::ThetaZFromNeedleDirection(after.direction_V))
                    .transpose();
            const Eigen::Vector3d measured = R_RG * (after.p_VN_um - before.p_VN_um);
            entry["measured_error_um"] = (measured - commanded_delta).norm();
            entry["measured_displacement_um"] = measured.norm();
            accuracy_measured[axis].push_back((measured - commanded_delta).norm());
          } else {
            entry["failure"] = have_after ? before.message : after.message;
          }
          accuracy_json.push_back(entry);
          before = after;
          have_before = have_after;
        }
        std::fprintf(stderr, "accuracy: axis %c done\n", "xyz"[axis]);
      }
      next_plan_id = loop.next_plan_id();
    }

    auto navigate = [&](bool tissue) {
      auto loop = make_loop(tissue);
      for (int n = 0; n < arguments.trials; ++n) {
        const auto kind = tissue ? ioct::sim::SceneKind::kTissue : ioct::sim::SceneKind::kAir;
        auto scene = MakeScene(kind, arguments.seed * 1000 + (tissue ? 500 : 0) + n);
        const ioct::sim::TissueModel model(scene);
        const double x0 = uniform(1000.0, 1500.0), y0 = uniform(800.0, 950.0);
        const double x = x0 + (tissue ? uniform(-200.0, 200.0) : uniform(-250.0, 250.0));
        const double y = y0 + (tissue ? uniform(1250.0, 1450.0) : uniform(700.0, 1200.0));
        // The surgeon brings the tip 150-250 um above the highest point of the retina on the way to the
        // target, so that t_A (horizontal) clears the curved retina.
        double highest_ilm_um = model.UndeformedIlmUm(x0, y0);
        for (int step = 1; step <= 20; ++step) {
          const double f = step / 20.0;
          highest_ilm_um =
              std::min(highest_ilm_um, model.UndeformedIlmUm(x0 + f * (x - x0), y0 + f * (y - y0)));
        }
        const Eigen::Vector3d start_V(x0, y0, highest_ilm_um - uniform(150.0, 250.0));
        Eigen::Vector3d target;
        std::optional<double> above_rpe_um;  // tissue: the depth from the RPE the service finds
        if (tissue) {
          ioct::sim::AScanAnatomy anatomy;
          model.Evaluate(x, y, 0.0, &anatomy);
          const double rpe_top_um = anatomy.boundary_um[static_cast<std::size_t>(anatomy.layer_count - 1)];
          above_rpe_um = 20.0;
          target = {x, y, rpe_top_um - *above_rpe_um};  // just above the RPE, in the subretinal target space
        } else {
          target = {x, y, std::min(start_V.z() + uniform(80.0, 200.0), model.UndeformedIlmUm(x, y) - 80.0)};
        }
        const double theta_z = uniform(-0.25, 0.25);
        for (int attempt = 0;; ++attempt) {
          (void)acknowledge();
          bench.ShowScene(scene, mount_at(theta_z, start_V));
          TrialRecord record = loop.Navigate(scene, &bench, target, above_rpe_um);
          record.experiment = tissue ? "insertion_tissue" : "navigation_air";
          record.trial = n;
          record.attempt = attempt;
          std::fprintf(stderr, "%s %d: %s error %.1f um, after correction %.1f um%s\n",
                       record.experiment.c_str(), n, record.ok ? "ok" : "FAILED", record.error_um,
                       record.error_after_correction_um,
                       record.ok ? "" : (" (" + record.failure + ")").c_str());
          if (arguments.verbose) {
            for (const auto& line : record.log) std::fprintf(stderr, "  %s\n", line.c_str());
          }
          // A protective stop stays latched: the operator resets it before anything moves, also the
          // retraction.
          const bool stopped_by_fault = !record.ok && acknowledge();
          // Back out the way it came (along t_B, then t_A) before the next eye.
          std::vector<Eigen::Vector3d> back(record.retract_R_um.rbegin(), record.retract_R_um.rend());
          const auto retracted = move(&loop, ioct::v1::PHASE_RETRACT, back);
          if (!retracted.ok) std::fprintf(stderr, "  retraction failed: %s\n", retracted.message.c_str());
          record.retried = stopped_by_fault && attempt < arguments.fault_retries;
          records.push_back(record);
          if (!record.retried) break;
          ++attempts_retried;
          std::fprintf(stderr, "  %s %d: run again on the same eye after the controller fault\n",
                       record.experiment.c_str(), n);
        }
      }
      next_plan_id = loop.next_plan_id();
    };
    if (run_air) navigate(false);
    if (run_tissue) navigate(true);

    // The table.
    std::printf(
        "\nioct-demo: closed-loop simulated subretinal injection (seed %llu, %d trials per experiment)\n",
        static_cast<unsigned long long>(arguments.seed), arguments.trials);
    std::printf("Tip-to-target error, Euclidean, geometric um, truth from the simulator (mean +- std)\n\n");
    std::printf("%-34s %5s %18s %18s %16s\n", "experiment", "n ok", "error", "after correction", "paper");
    if (run_accuracy) {
      for (int axis = 0; axis < 3; ++axis) {
        char name[64];
        std::snprintf(name, sizeof(name), "robot accuracy %c, 500 um (volume)", "xyz"[axis]);
        std::printf("%-34s %5zu %18s %18s %16s\n", name, accuracy_measured[axis].size(),
                    Show(Of(accuracy_measured[axis])).c_str(), "-", "5 +- 2 (robot)");
        std::snprintf(name, sizeof(name), "robot accuracy %c, 500 um (truth)", "xyz"[axis]);
        std::printf("%-34s %5zu %18s %18s %16s\n", name, accuracy_true[axis].size(),
                    Show(Of(accuracy_true[axis])).c_str(), "-", "");
      }
    }
    std::vector<ioct::demo::ErrorGroup> groups;
    for (const std::string experiment : {"navigation_air", "insertion_tissue"}) {
      std::vector<double> before, after, pose, planning, execution;
      int attempted = 0;
      for (const auto& r : records) {
        if (r.experiment != experiment || r.retried) continue;  // a retried attempt: its retry counts
        ++attempted;
        if (!r.ok) continue;
        before.push_back(r.error_um);
        after.push_back(r.error_after_correction_um);
        pose.push_back(r.timing.pose_ms);
        planning.push_back(r.timing.planning_ms);
        execution.push_back(r.timing.execution_ms);
      }
      if (attempted == 0) continue;
      const bool air = experiment == "navigation_air";
      std::printf("%-34s %2zu/%-2d %18s %18s %16s\n",
                  air ? "navigation in air" : "insertion near the RPE (tissue)", before.size(), attempted,
                  Show(Of(before)).c_str(), Show(Of(after)).c_str(), air ? "24 +- 5" : "32 +- 4");
      std::printf(
          "%-34s %5s pose %s ms, planning %s ms, execution %s ms (controller, plan sent to motion end)\n",
          "  timing", "", Show(Of(pose)).c_str(), Show(Of(planning)).c_str(), Show(Of(execution)).c_str());
      groups.push_back({air ? "air" : "tissue", before, air ? 24.0 : 32.0});
      groups.push_back({air ? "air corrected" : "tissue corrected", after, -1.0});
    }
    if (attempts_retried > 0) {
      std::printf("%d navigation attempt(s) stopped by a controller fault were run again after the operator's "
                  "fault reset (listed above; JSON: retried)\n",
                  attempts_retried);
    }
    std::printf("Paper timing (RTX 2080Ti): pose 232 ms, planning 188 ms.\n");
    if (igtl) {
      std::vector<double> copy_ms = igtl->volume_copy_ms();
      std::sort(copy_ms.begin(), copy_ms.end());
      std::printf(
          "OpenIGTLink: %llu volumes published (volume copy median %.1f ms, max %.1f ms), %llu IMAGEs "
          "made, %llu replaced before theirs was made, %llu coalesced for slow clients, %llu clients "
          "dropped\n",
          static_cast<unsigned long long>(igtl->volumes_published()),
          copy_ms.empty() ? 0.0 : copy_ms[copy_ms.size() / 2], copy_ms.empty() ? 0.0 : copy_ms.back(),
          static_cast<unsigned long long>(igtl_bridge->images_sent()),
          static_cast<unsigned long long>(igtl_bridge->volumes_skipped()),
          static_cast<unsigned long long>(igtl_bridge->server().images_coalesced()),
          static_cast<unsigned long long>(igtl_bridge->server().clients_dropped()));
      std::fflush(stdout);
      // The last messages reach the clients before the process ends (a slow client: at most 10 s).
      if (!igtl_bridge->Drain(std::chrono::seconds(10)))
        std::fprintf(stderr, "ioct-demo: OpenIGTLink: not everything reached the clients within 10 s\n");
    }

    if (!groups.empty() && !arguments.plot.empty()) {
      if (ioct::demo::WriteErrorPlot(groups, "ioct-demo: tip-to-target error (truth, geometric)",
                                     arguments.plot)) {
        std::printf("plot: %s\n", arguments.plot.c_str());
      } else {
        std::fprintf(stderr, "ioct-demo: could not write the plot %s\n", arguments.plot.c_str());
      }
    }
    if (!arguments.json.empty()) {
      nlohmann::json out = {
          {"seed", arguments.seed},
          {"processes", {"ioct-drive-sim", "ioct-modbus-sim", "ioct-controller", "ioct-sim microscope"}},
          {"run_dir", arguments.run_dir},
          {"controller_faults_acknowledged", faults_acknowledged},
          {"attempts_retried_after_fault", attempts_retried},
          {"fault_retries", arguments.fault_retries},
          {"trials_per_experiment", arguments.trials},
          {"correction_threshold_um", arguments.threshold_um},
          {"staged", arguments.staged},
          {"stop_before_contact", arguments.stop_before_contact},
          {"fuse_odometry", arguments.fuse_odometry},
          {"volumes_at_rest", arguments.volumes_at_rest},
          {"joint_error_mean_um", bench_options.joint_error_mean_um},
          {"joint_error_sd_um", bench_options.joint_error_sd_um},
          {"accuracy", accuracy_json},
          {"trials", nlohmann::json::array()}};
      for (const auto& r : records) out["trials"].push_back(ToJson(r));
      std::ofstream file(arguments.json);
      file << out.dump(2) << "\n";
      if (!file) {
        std::fprintf(stderr, "ioct-demo: could not write %s\n", arguments.json.c_str());
        return 1;
      }
      std::printf("json: %s\n", arguments.json.c_str());
    }
    int failed = 0, trials = 0;  // each trial's last attempt
    for (const auto& r : records) {
      if (r.retried) continue;
      ++trials;
      failed += r.ok ? 0 : 1;
    }
    if (failed > 0) {
      std::printf("%d of %d trials did not complete (each is listed above with its reason); exit status 3\n",
                  failed, trials);
    }
    return failed == 0 ? 0 : 3;
  } catch (const std::exception& error) {
    std::fprintf(stderr, "ioct-demo: %s\n", error.what());
    return 2;
  }
}
