// ioct-eval-pose: accuracy and speed of the needle pose pipeline (issue 5).
//   ioct-eval-pose [--count N] [--seed S] [--lost-fraction F] [--width-scale W] [--projection-model M]
//                  [--bscan-model M] [--engine opencv|libtorch] [--threads T] [--real-npz-dir DIR] [--json]
//                  [--json-file FILE] [--debug-png-dir DIR] [--debug-count N]
// Renders N simulated volumes (tools/sim RandomScene, alternating air and tissue scenes, each seed its
// own eye, needle pose and speckle) twice: with no B-scan lost and with F (default 0.2) lost, runs the
// pipeline with the trained networks, and prints the tip error (3-D, um, in V with optical depth
// against the simulator's optical tip), the theta_z / theta_y errors (deg; theta_y against the pitch as
// it appears in optical depth), the geometric-depth tip error, the status counts and the timing
// (volume complete -> pose; for ok poses and for every volume), and the theta_z error of the projection
// stage alone wherever it fitted a line. With --real-npz-dir it also runs the real needle volumes and fits
// one rigid transform between the robot's poses and the estimated tips (rigid_fit.h).
// Per simulated run it also breaks the tip error down (tip_error_breakdown.h: along the needle axis,
// lateral, normal; by scene kind, contact state and needle kind) and prints that table to stderr.
// --json-file writes the JSON to FILE as well; --debug-png-dir writes the projection and virtual B-scan
// images (debug_images.h) of every real volume and of the first --debug-count (default 4) simulated ones.

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <numeric>
#include <optional>
#include <string>
#include <vector>

#include "debug_images.h"
#include "ioct/hal/command_line.h"
#include "ioct/host/allocator_tuning.h"
#include "ioct/host/calibration.h"
#include "ioct/host/intensity_bscan_classifier.h"
#include "ioct/host/needle_pose.h"
#include "ioct/host/segmenter.h"
#include "ioct/host/volume_io.h"
#include "ioct/sim/renderer.h"
#include "ioct/sim/scene_parameters.h"
#include "tip_error_breakdown.h"

namespace {

using nlohmann::json;

struct Options {
  int count = 200;
  std::uint64_t seed = 1000;
  double lost_fraction = 0.2;
  double width_scale = 1.0;  // < 1 shrinks the A-scan count (faster smoke runs), spacing kept
  std::string projection_model = std::string(IOCT_HOST_MODELS_DIR) + "/projection.onnx";
  std::string bscan_model = std::string(IOCT_HOST_MODELS_DIR) + "/bscan.onnx";
  ioct::host::SegmenterEngine engine = ioct::host::SegmenterEngine::kOpenCvDnn;
  int threads = 2;
  std::string real_npz_dir;
  std::string real_split = "all";  // all | training | validation (files in name order, every 5th validates)
  int real_limit = 0;              // > 0: at most this many files of the split (quick runs)
  bool tip_fit = true;             // false: the networks' tip only (the pipeline before issue 11)
  std::vector<std::pair<std::string, double>> tip_fit_settings;  // --tip-fit NAME=VALUE
  double gate_probability = -1.0;  // >= 0: overrides NeedlePoseOptions::gate_probability (0 = no gate)
  bool per_volume = false;         // one line per simulated volume on stderr (its error and the tip fit)
  bool json = false;
  std::string json_file;      // also write the JSON here
  std::string debug_png_dir;  // diagnostic images (debug_images.h) when set
  int debug_count = 4;        // simulated volumes with images, per run
};

using ioct::eval::Quantile;

void WriteDebugImages(const Options& options, const ioct::host::NeedlePoseEstimator& estimator,
                      const ioct::host::VolumeGeometry& g, const ioct::host::NeedlePose& pose,
                      const std::string& name, std::optional<Eigen::Vector3d> truth) {
  if (options.debug_png_dir.empty()) return;
  std::filesystem::create_directories(options.debug_png_dir);
  std::string error;
  if (!ioct::eval::WritePoseDebugImages(estimator, g, pose, options.debug_png_dir + "/" + name,
                                        {.truth_p_VN_um = truth}, &error)) {
    std::cerr << "ioct-eval-pose: debug images: " << error << "\n";
  }
}

// The q-quantile of the errors with every volume that gave no pose counted as an infinite error.
// The failures sort last: the quantile's position among all volumes either falls among the errors (their
// quantile at the same position) or reaches a failure (infinite).
double QuantileWithFailures(const std::vector<double>& errors, int volumes, double q) {
  const std::size_t n = errors.size(), all = std::max(static_cast<std::size_t>(std::max(volumes, 0)), n);
  if (all == 0) return std::numeric_limits<double>::quiet_NaN();
  const double position = q * static_cast<double>(all - 1);
  if (n == 0 || position > static_cast<double>(n - 1)) return std::numeric_limits<double>::infinity();
  return ioct::eval::Quantile(errors, n > 1 ? position / static_cast<double>(n - 1) : 0.0);
}

// JSON has no infinity: an infinite quantile is written as the string "inf".
json Finite(double value) { return std::isfinite(value) ? json(value) : json("inf"); }

json Stats(const std::vector<double>& values) {
  if (values.empty()) return {{"count", 0}};
  return {{"count", values.size()},
          {"median", Quantile(values, 0.5)},
          {"p95", Quantile(values, 0.95)},
          {"mean", std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(values.size())},
          {"max", *std::max_element(values.begin(), values.end())}};
}

std::unique_ptr<ioct::host::NeedlePoseEstimator> MakeEstimator(const Options& options) {
  ioct::host::SegmenterOptions projection{
      .model_path = options.projection_model, .engine = options.engine, .threads = options.threads};
  ioct::host::SegmenterOptions bscan = projection;
  bscan.model_path = options.bscan_model;
  ioct::host::NeedlePoseOptions pose;
  pose.threads = options.threads;
  pose.fit_tip_in_volume = options.tip_fit;
  if (options.gate_probability >= 0.0) pose.gate_probability = options.gate_probability;
  ioct::host::NeedleTipFitOptions& fit = pose.tip_fit;
  const std::map<std::string, double*> fields = {{"background_quantile", &fit.background_quantile},
                                                 {"corridor_half_width_um", &fit.corridor_half_width_um},
                                                 {"reference_length_um", &fit.reference_length_um},
                                                 {"depth_above_um", &fit.depth_above_um},
                                                 {"depth_below_um", &fit.depth_below_um},
                                                 {"footprint_level", &fit.footprint_level},
                                                 {"bridge_gap_um", &fit.bridge_gap_um},
                                                 {"track_depth_um", &fit.track_depth_um},
                                                 {"max_surface_slope", &fit.max_surface_slope},
                                                 {"end_level", &fit.end_level},
                                                 {"front_length_um", &fit.front_length_um},
                                                 {"model_sigma_um", &fit.model_sigma_um},
                                                 {"covariance_scale", &fit.covariance_scale},
                                                 {"max_surface_incoherence", &fit.max_surface_incoherence},
                                                 {"behind_um", &fit.behind_um},
                                                 {"shadow_depth_um", &fit.shadow_depth_um},
                                                 {"max_reflection_um", &fit.max_reflection_um},
                                                 {"shadow_fraction", &fit.shadow_fraction},
                                                 {"below_tissue_level", &fit.below_tissue_level},
                                                 {"min_contrast_sigma", &fit.min_contrast_sigma},
                                                 {"border_pitches", &fit.border_pitches},
                                                 {"bevel_length_um", &fit.bevel_length_um},
                                                 {"elevation_length_um", &fit.elevation_length_um}};
  for (const auto& [name, value] : options.tip_fit_settings) {
    const auto field = fields.find(name);
    if (field == fields.end()) {
      std::string names;
      for (const auto& entry : fields) names += " " + entry.first;
      throw std::invalid_argument("--tip-fit " + name +
                                  ": not a NeedleTipFitOptions field; accepted:" + names);
    }
    *field->second = value;
  }
  return std::make_unique<ioct::host::NeedlePoseEstimator>(ioct::host::MakeSegmenter(projection),
                                                           ioct::host::MakeBScanClasses(bscan), pose);
}

json EvaluateSimulated(const Options& options, double lost_fraction,
                       ioct::host::NeedlePoseEstimator* estimator) {
  std::vector<double> tip_um, tip_geometric_um, theta_z_deg, theta_y_deg, total_ms, all_ms,
      projection_theta_z_deg;
  std::map<std::string, int> statuses;
  std::vector<ioct::eval::TipErrorRecord> records;
  // Per group ("all", "scene=...", "needle=..."): volumes, and the tip errors of those that gave a pose.
  std::map<std::string, std::pair<int, std::vector<double>>> groups;
  int inside_95 = 0, covariance_checked = 0;  // true tips inside the reported 95 % ellipsoid
  std::map<std::string, int> tip_fit_codes;
  ioct::host::Volume volume;
  ioct::sim::GroundTruth truth;
  ioct::host::NeedlePose pose;
  for (int n = 0; n < options.count; ++n) {
    const auto kind = n % 2 == 0 ? ioct::sim::SceneKind::kTissue : ioct::sim::SceneKind::kAir;
    // The scene is laid out in the (possibly narrower) geometry, so that the needle lies inside it.
    ioct::host::VolumeGeometry geometry;
    if (options.width_scale < 1.0) {
      geometry.ascan_count = std::max(64, static_cast<int>(geometry.ascan_count * options.width_scale));
    }
    ioct::sim::SceneParameters scene =
        ioct::sim::RandomScene(kind, options.seed + static_cast<std::uint64_t>(n), geometry);
    scene.imaging.lost_bscan_fraction = lost_fraction;
    ioct::sim::RenderVolume(scene, &volume, &truth, {.threads = options.threads});
    estimator->Estimate(volume, nullptr, &pose);
    ++statuses[ioct::host::PoseCodeName(pose.code)];
    const Eigen::Vector3d truth_optical(truth.p_VN_um.x(), truth.p_VN_um.y(), truth.tip_optical_depth_um);
    if (n < options.debug_count) {
      char name[64];
      std::snprintf(name, sizeof name, "sim_lost%02d_%03d_%s_%s",
                    static_cast<int>(lost_fraction * 100.0 + 0.5), n, ioct::sim::SceneKindName(kind),
                    ioct::host::PoseCodeName(pose.code));
      WriteDebugImages(options, *estimator, volume.geometry(), pose, name, truth_optical);
    }
    all_ms.push_back(pose.timing.total_ms);
    if (pose.summary.projection_ok) {
      // Stage 3 alone (the projection line), whatever the later stages did.
      projection_theta_z_deg.push_back(
          std::abs(std::remainder(pose.theta_z_rad - truth.theta_z_rad, 2.0 * std::numbers::pi)) * 180.0 /
          std::numbers::pi);
    }
    const std::string scene_group = std::string("scene=") + ioct::sim::SceneKindName(kind);
    const std::string needle_group = std::string("needle=") + ioct::sim::NeedleKindName(scene.needle.kind);
    for (const std::string& group : {std::string("all"), scene_group, needle_group}) ++groups[group].first;
    if (!pose.ok()) continue;
    ++tip_fit_codes[pose.summary.tip_fit];
    tip_um.push_back((pose.p_VN_um - truth_optical).norm());
    for (const std::string& group : {std::string("all"), scene_group, needle_group})
      groups[group].second.push_back(tip_um.back());
    // The true tip against the reported 95 % ellipsoid (squared Mahalanobis distance).
    const Eigen::Vector3d error_V = pose.p_VN_um - truth_optical;
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(pose.tip_covariance_um2);
    const double d2 = ldlt.info() == Eigen::Success ? error_V.dot(ldlt.solve(error_V))
                                                    : std::numeric_limits<double>::quiet_NaN();
    if (std::isfinite(d2)) {
      ++covariance_checked;
      inside_95 += d2 <= ioct::host::kChiSquare95ThreeDof ? 1 : 0;
    }
    tip_geometric_um.push_back((pose.p_VN_geometric_um - truth.p_VN_um).norm());
    theta_z_deg.push_back(
        std::abs(std::remainder(pose.theta_z_rad - truth.theta_z_rad, 2.0 * std::numbers::pi)) * 180.0 /
        std::numbers::pi);
    theta_y_deg.push_back(std::abs(pose.theta_y_rad - truth.theta_y_optical_rad) * 180.0 / std::numbers::pi);
    total_ms.push_back(pose.timing.total_ms);
    records.push_back(
        {.scene = ioct::sim::SceneKindName(kind),
         .contact_state = truth.contact_state,
         .needle_kind = ioct::sim::NeedleKindName(scene.needle.kind),
         .error = ioct::eval::DecomposeTipError(pose.p_VN_um - truth_optical, truth.theta_z_rad,
                                                truth.theta_y_optical_rad),
         .theta_z_error_deg = theta_z_deg.back(),
         .theta_y_error_deg = (pose.theta_y_rad - truth.theta_y_optical_rad) * 180.0 / std::numbers::pi});
    if (options.per_volume) {
      const auto& e = records.back().error;
      std::fprintf(stderr,
                   "volume %3d %-6s %-8s %-5s along %8.1f lateral %7.1f normal %7.1f  tip_fit %-12s moved "
                   "%7.1f um tissue %d d2 %.2f theta_y %.2f err %+.2f deg roll %+.2f rad theta_z %+.2f rad "
                   "step %.1f %.1f um "
                   "incoherence %.2f\n",
                   n, ioct::sim::SceneKindName(kind), truth.contact_state.c_str(),
                   ioct::sim::NeedleKindName(scene.needle.kind), e.along_um, e.lateral_um, e.normal_um,
                   pose.summary.tip_fit.c_str(), pose.summary.tip_fit_moved_um,
                   pose.summary.tissue_in_slice ? 1 : 0, d2,
                   truth.theta_y_optical_rad * 180.0 / std::numbers::pi, records.back().theta_y_error_deg,
                   scene.needle.bevel_roll_rad, truth.theta_z_rad, pose.summary.tip_fit_surface_step_x_um,
                   pose.summary.tip_fit_surface_step_y_um, pose.summary.tip_fit_surface_incoherence);
    }
    if (!options.json && n % 20 == 0) {
      std::cerr << "volume " << n << ": tip error " << tip_um.back() << " um, " << pose.timing.total_ms
                << " ms\n";
    }
  }
  const json breakdown = ioct::eval::TipErrorBreakdown(records);
  std::cerr << "tip error breakdown, " << lost_fraction * 100.0 << " % B-scans lost (um, deg; in the true "
            << "needle frame: along = beyond the tip, normal = below the axis):\n"
            << ioct::eval::TipErrorBreakdownTable(breakdown);
  json found = json::object();
  std::cerr << "found rate and tip error (um) per group, " << lost_fraction * 100.0
            << " % lost; p95 counts a volume without a pose as an infinite error:\n";
  for (const auto& [group, entry] : groups) {
    const auto& [volumes, errors] = entry;
    const double median_found = ioct::eval::Quantile(errors, 0.5),
                 p95_found = ioct::eval::Quantile(errors, 0.95);
    const double p95_all = QuantileWithFailures(errors, volumes, 0.95);
    found[group] = {{"volumes", volumes},
                    {"found", errors.size()},
                    {"found_rate", volumes > 0 ? static_cast<double>(errors.size()) / volumes : 0.0},
                    {"tip_error_median_found_um", Finite(median_found)},
                    {"tip_error_p95_found_um", Finite(p95_found)},
                    {"tip_error_p95_failures_infinite_um", Finite(p95_all)}};
    char line[200];
    std::snprintf(line, sizeof line,
                  "  %-14s found %3zu / %3d  median %7.1f  p95 %7.1f  p95 incl. failures %7.1f\n",
                  group.c_str(), errors.size(), volumes, median_found, p95_found, p95_all);
    std::cerr << line;
  }
  return {
      {"lost_fraction", lost_fraction},
      {"volumes", options.count},
      {"statuses", statuses},
      {"found", found},
      {"tip_fit_codes", tip_fit_codes},
      {"covariance_coverage_95",
       {{"checked", covariance_checked},
        {"inside", inside_95},
        {"fraction", covariance_checked > 0 ? static_cast<double>(inside_95) / covariance_checked : 0.0}}},
      {"tip_error_um", Stats(tip_um)},
      {"tip_error_geometric_um", Stats(tip_geometric_um)},
      {"theta_z_error_deg", Stats(theta_z_deg)},
      {"theta_y_error_deg", Stats(theta_y_deg)},
      {"total_ms", Stats(total_ms)},
      {"total_ms_all_volumes", Stats(all_ms)},
      {"projection_theta_z_error_deg", Stats(projection_theta_z_deg)},
      {"breakdown", breakdown}};
}

// The hexapod's rotations (U, V, W about X, Y, Z, degrees, applied as Rz(W) Ry(V) Rx(U)): an assumption
// about the upstream dataset, stated in docs/vision.md.
Eigen::Matrix3d HexapodRotation(const std::array<double, 6>& pose) {
  const double k = std::numbers::pi / 180.0;
  return (Eigen::AngleAxisd(pose[5] * k, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pose[4] * k, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(pose[3] * k, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// Robot-consistency of the tips on the real needle volumes: T_VR (rotation, per-axis scale, translation) and
// the tool offset p_EN fitted to (robot pose, tip) pairs by host/calibration, with the residual of every
// sample (also per V axis) and the leave-one-out residual (each sample predicted by the fit of all the
// others). With a knot spacing the fit also has the OCT's depth drift, piecewise linear in the
// acquisition time (host/calibration.h).
json RobotConsistency(const std::vector<ioct::host::CalibrationSample>& samples, double depth_drift_knot_s) {
  json out = {{"samples", samples.size()}};
  const ioct::host::CalibrationOptions options{
      .fit_scale = true, .fit_tip_offset = true, .depth_drift_knot_s = depth_drift_knot_s};
  if (samples.size() < 8) {
    out["message"] = "fewer than 8 tips with robot poses: no fit";
    return out;
  }
  const ioct::host::CalibrationResult all = ioct::host::FitRobotToVolume(samples, options);
  out["fit"] = all.Summary();
  if (!all.ok()) return out;
  out["rms_um"] = all.rms_residual_um;
  out["residual_um"] = Stats(all.residuals_um);
  out["scale"] = {all.scale.x(), all.scale.y(), all.scale.z()};
  out["tip_offset_um"] = {all.p_EN.x(), all.p_EN.y(), all.p_EN.z()};
  if (!all.depth_drift_um.empty()) {
    out["depth_drift_knot_s"] = all.depth_drift_knot_s;
    out["depth_drift_um"] = all.depth_drift_um;
  }
  Eigen::Vector3d sum2_axes = Eigen::Vector3d::Zero();
  for (const auto& sample : samples) sum2_axes += (all.Map(sample) - sample.p_VN).cwiseAbs2();
  const Eigen::Vector3d rms_axes = (sum2_axes / static_cast<double>(samples.size())).cwiseSqrt();
  out["rms_per_axis_um"] = {rms_axes.x(), rms_axes.y(), rms_axes.z()};
  std::vector<double> loo;
  std::vector<ioct::host::CalibrationSample> others(samples.size() - 1);
  for (std::size_t n = 0; n < samples.size(); ++n) {
    std::copy(samples.begin(), samples.begin() + static_cast<std::ptrdiff_t>(n), others.begin());
    std::copy(samples.begin() + static_cast<std::ptrdiff_t>(n) + 1, samples.end(),
              others.begin() + static_cast<std::ptrdiff_t>(n));
    const ioct::host::CalibrationResult fit = ioct::host::FitRobotToVolume(others, options);
    if (!fit.ok()) continue;
    loo.push_back((fit.Map(samples[n]) - samples[n].p_VN).norm());
  }
  double sum2 = 0.0;
  for (const double r : loo) sum2 += r * r;
  out["leave_one_out_rms_um"] = loo.empty() ? 0.0 : std::sqrt(sum2 / static_cast<double>(loo.size()));
  out["leave_one_out_um"] = Stats(loo);
  return out;
}

// The knot spacing of the OCT depth drift in the real data's second robot fit, s: about ten validation
// files per knot (docs/vision.md).
constexpr double kDepthDriftKnotS = 3600.0;

// The upstream Laves files are named after their acquisition time (Unix seconds, e.g.
// "1565077585.577977.npz"); nullopt for a name that is not one number.
std::optional<double> AcquisitionTimeFromName(const std::string& stem) {
  double value = 0.0;
  const char* end = stem.data() + stem.size();
  const auto [rest, error] = std::from_chars(stem.data(), end, value);
  if (error != std::errc{} || rest != end || !std::isfinite(value)) return std::nullopt;
  return value;
}

json EvaluateReal(const Options& options, ioct::host::NeedlePoseEstimator* estimator) {
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(options.real_npz_dir)) {
    if (entry.path().extension() == ".npz") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  // The split is by file: in name order, every 5th file (index % 5 == 4) is validation, the rest training.
  std::vector<std::filesystem::path> chosen;
  for (std::size_t n = 0; n < files.size(); ++n) {
    const bool validation = n % 5 == 4;
    if (options.real_split == "all" || (options.real_split == "validation") == validation)
      chosen.push_back(files[n]);
  }
  if (options.real_limit > 0 && static_cast<int>(chosen.size()) > options.real_limit)
    chosen.resize(static_cast<std::size_t>(options.real_limit));
  json per_file = json::array();
  std::vector<ioct::host::CalibrationSample> samples;
  bool all_timed = true;  // every sample's file name gave its acquisition time
  std::map<std::string, int> statuses, tip_fit_codes;
  std::vector<double> total_ms;
  ioct::host::Volume volume;
  ioct::host::NeedlePose pose;
  for (const auto& file : chosen) {
    ioct::host::VolumeFileInfo info;
    const ioct::host::FileStatus status = ioct::host::ReadVolumeFile(file.string(), {}, &volume, &info);
    if (!status.ok()) {
      ++statuses["file_error"];
      per_file.push_back(
          {{"file", file.filename().string()}, {"status", "file_error"}, {"message", status.message()}});
      continue;
    }
    estimator->Estimate(volume, nullptr, &pose);
    ++statuses[ioct::host::PoseCodeName(pose.code)];
    total_ms.push_back(pose.timing.total_ms);
    if (chosen.size() <= 50) {
      WriteDebugImages(options, *estimator, volume.geometry(), pose,
                       "real_" + file.stem().string() + "_" + ioct::host::PoseCodeName(pose.code),
                       std::nullopt);
    }
    json row = {{"file", file.filename().string()}, {"status", ioct::host::PoseCodeName(pose.code)}};
    if (pose.ok()) {
      ++tip_fit_codes[pose.summary.tip_fit];
      row["p_VN_um"] = {pose.p_VN_um.x(), pose.p_VN_um.y(), pose.p_VN_um.z()};
      row["theta_z_rad"] = pose.theta_z_rad;
      row["theta_y_rad"] = pose.theta_y_rad;
      row["orientation"] = pose.summary.orientation;
      row["tip_fit"] = pose.summary.tip_fit;
      row["tip_fit_moved_um"] = pose.summary.tip_fit_moved_um;
      row["tip_fit_surface_incoherence"] = pose.summary.tip_fit_surface_incoherence;
      if (info.robot_pose.present) {
        const auto& v = info.robot_pose.values;
        const std::optional<double> time_s = AcquisitionTimeFromName(file.stem().string());
        all_timed = all_timed && time_s.has_value();
        samples.push_back({.p_RN = Eigen::Vector3d(1000.0 * v[0], 1000.0 * v[1], 1000.0 * v[2]),  // mm -> um
                           .p_VN = pose.p_VN_um,
                           .R_RE = HexapodRotation(v),
                           .time_s = time_s.value_or(0.0)});
      }
    } else {
      row["message"] = pose.message;
    }
    per_file.push_back(row);
  }
  json out = {{"split", options.real_split},
              {"volumes", chosen.size()},
              {"statuses", statuses},
              {"tip_fit_codes", tip_fit_codes},
              {"tips_found", statuses["ok"]},
              {"found_rate", chosen.empty() ? 0.0 : static_cast<double>(statuses["ok"]) / chosen.size()},
              {"total_ms", Stats(total_ms)},
              {"robot_consistency", RobotConsistency(samples, 0.0)},
              {"files", per_file}};
  // The same fit with the OCT's depth drift (docs/vision.md): where the file names give the times.
  out["robot_consistency_depth_drift"] =
      all_timed ? RobotConsistency(samples, kDepthDriftKnotS)
                : json{{"message", "a file name is not an acquisition time (Unix seconds): no drift fit"}};
  const auto figure = [](const json& rc, const char* key) {
    return rc.contains(key) ? rc[key].dump() : std::string("-");
  };
  const json& rc = out["robot_consistency"];
  const json& drift = out["robot_consistency_depth_drift"];
  std::cerr << "real (" << options.real_split << "): " << statuses["ok"] << " of " << chosen.size()
            << " tips found; robot-consistency RMS " << figure(rc, "rms_um") << " um, leave-one-out RMS "
            << figure(rc, "leave_one_out_rms_um") << " um; with the depth drift " << figure(drift, "rms_um")
            << " um, leave-one-out " << figure(drift, "leave_one_out_rms_um") << " um\n";
  return out;
}

Options Parse(int argc, char** argv) {
  Options options;
  for (int n = 1; n < argc; ++n) {
    const std::string flag = argv[n];
    auto value = [&]() -> std::string {
      if (n + 1 >= argc) throw std::invalid_argument(flag + " needs a value");
      return argv[++n];
    };
    if (flag == "--help" || flag == "-h") {
      std::cout
          << "usage: ioct-eval-pose [--count N] [--seed S] [--lost-fraction F] [--width-scale W]\n"
             "                      [--projection-model M] [--bscan-model M] [--engine opencv|libtorch]\n"
             "                      [--threads T] [--real-npz-dir DIR] [--real-split "
             "all|training|validation]\n"
             "                      [--real-limit N] [--no-tip-fit] [--gate-probability P] [--tip-fit "
             "NAME=VALUE]... [--per-volume] "
             "[--json] [--json-file FILE]\n"
             "                      [--debug-png-dir DIR] [--debug-count N]\n"
             "See docs/vision.md (\"Evaluation tool\") for what each prints.\n";
      std::exit(0);
    } else if (flag == "--count") {
      options.count = ioct::hal::ParseInt(flag, value(), 0, 100000);
    } else if (flag == "--seed") {
      options.seed = ioct::hal::ParseUnsigned(flag, value());
    } else if (flag == "--lost-fraction") {
      options.lost_fraction = ioct::hal::ParseNumber(flag, value(), 0.0, 0.9);
    } else if (flag == "--width-scale") {
      options.width_scale = ioct::hal::ParseNumber(flag, value(), 0.01, 1.0);
    } else if (flag == "--projection-model") {
      options.projection_model = value();
    } else if (flag == "--bscan-model") {
      options.bscan_model = value();
    } else if (flag == "--engine") {
      const std::string engine = value();
      if (engine != "opencv" && engine != "libtorch")
        throw std::invalid_argument("--engine: opencv or libtorch");
      options.engine = engine == "opencv" ? ioct::host::SegmenterEngine::kOpenCvDnn
                                          : ioct::host::SegmenterEngine::kLibTorch;
    } else if (flag == "--threads") {
      options.threads = ioct::hal::ParseInt(flag, value(), 1, 64);
    } else if (flag == "--real-npz-dir") {
      options.real_npz_dir = value();
    } else if (flag == "--real-split") {
      options.real_split = value();
      if (options.real_split != "all" && options.real_split != "training" &&
          options.real_split != "validation")
        throw std::invalid_argument("--real-split: all, training or validation (got '" + options.real_split +
                                    "')");
    } else if (flag == "--real-limit") {
      options.real_limit = ioct::hal::ParseInt(flag, value(), 0, 1000000);
    } else if (flag == "--gate-probability") {
      options.gate_probability = ioct::hal::ParseNumber(flag, value(), 0.0, 1.0);
    } else if (flag == "--tip-fit") {
      const std::string setting = value();
      const std::size_t equals = setting.find('=');
      if (equals == std::string::npos || equals == 0)
        throw std::invalid_argument(
            "--tip-fit: expected NAME=NUMBER (a field of host/needle_tip_fit.h), got '" + setting + "'");
      const std::string name = setting.substr(0, equals);
      options.tip_fit_settings.emplace_back(
          name,
          ioct::hal::ParseNumber(flag + " " + name, setting.substr(equals + 1),
                                 std::numeric_limits<double>::lowest(), std::numeric_limits<double>::max()));
    } else if (flag == "--per-volume") {
      options.per_volume = true;
    } else if (flag == "--no-tip-fit") {
      options.tip_fit = false;
    } else if (flag == "--json") {
      options.json = true;
    } else if (flag == "--json-file") {
      options.json_file = value();
    } else if (flag == "--debug-png-dir") {
      options.debug_png_dir = value();
    } else if (flag == "--debug-count") {
      options.debug_count = ioct::hal::ParseInt(flag, value(), 0, 100000);
    } else {
      throw std::invalid_argument("unknown argument " + flag + " (--help lists the options)");
    }
  }
  return options;
}

}  // namespace

int main(int argc, char** argv) {
  if (const auto tuning = ioct::host::TuneAllocatorForLargeBuffers(); !tuning.applied)
    std::cerr << "ioct-eval-pose: warning: " << tuning.message << "\n";
  try {
    const Options options = Parse(argc, argv);
    auto estimator = MakeEstimator(options);
    json out;
    out["networks"] = {{"projection", options.projection_model}, {"bscan", options.bscan_model}};
    if (options.count > 0) {
      out["simulated"] = json::array({EvaluateSimulated(options, 0.0, estimator.get())});
      if (options.lost_fraction > 0.0) {
        out["simulated"].push_back(EvaluateSimulated(options, options.lost_fraction, estimator.get()));
      }
    }
    if (!options.real_npz_dir.empty()) out["real"] = EvaluateReal(options, estimator.get());
    std::cout << (options.json ? out.dump() : out.dump(2)) << std::endl;
    if (!options.json_file.empty()) {
      std::ofstream file(options.json_file);
      file << out.dump(2) << "\n";
      if (!file) {
        std::cerr << "ioct-eval-pose: cannot write " << options.json_file << "\n";
        return 2;
      }
    }
    return 0;
  } catch (const std::exception& error) {
    std::cerr << "ioct-eval-pose: " << error.what() << "\n";
    return 2;
  }
}
