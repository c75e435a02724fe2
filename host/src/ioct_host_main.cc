// ioct-host: the host service's command line (issue 5 contract).
//   ioct-host estimate --volume FILE [--json] [options]   5-DoF needle pose of one volume
//   ioct-host layers --volume FILE [--bscan J] --json      ILM / RPE of one B-scan
// Prints one JSON object (with --json) whose "status" is "ok" or an error code. Exit status: 0 ok,
// 1 the pipeline ran but found no pose (status says why), 2 bad usage, unreadable file or model.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "ioct/hal/command_line.h"
#include "ioct/host/allocator_tuning.h"
#include "ioct/host/heidelberg_vol_reader.h"
#include "ioct/host/intensity_bscan_classifier.h"
#include "ioct/host/layer_boundaries.h"
#include "ioct/host/layer_surfaces.h"
#include "ioct/host/needle_pose.h"
#include "ioct/host/segmenter.h"
#include "ioct/host/volume_io.h"

namespace {

using ioct::host::NeedlePose;
using nlohmann::json;

constexpr const char* kUsage =
    "usage:\n"
    "  ioct-host estimate --volume FILE [--json] [--projection-model FILE.onnx|.pt]\n"
    "                     [--bscan-model FILE|classical] [--engine opencv|libtorch] [--device cpu|cuda|opencl]\n"
    "                     [--threads N] [--warmup N] [--spacing-x-um X] [--spacing-y-um Y]\n"
    "                     [--spacing-z-um Z]\n"
    "  ioct-host layers --volume FILE [--bscan J] --json [--bscan-model FILE] [--engine ...]\n"
    "                   [--network-weight W]   (0 = the image's edges only)\n"
    "Reads .nrrd/.nhdr, .npz (needle volumes; spacing flags override the dataset's 3 mm / 64 and\n"
    "3 mm / 512 um) and .vol (Heidelberg). Models default to " IOCT_HOST_MODELS_DIR
    "/{projection,bscan}.onnx.\n";

struct UsageError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

// `parse`'s value; a refused flag value (ioct/hal/command_line.h) becomes a UsageError (exit 2, usage).
template <typename Parse>
auto UsageOnRefusal(Parse parse) {
  try {
    return parse();
  } catch (const ioct::hal::CommandLineError& error) {
    throw UsageError(error.what());
  }
}

struct Arguments {
  std::string command;
  std::map<std::string, std::string> values;
  bool json = false;

  std::optional<std::string> Get(const std::string& key) const {
    const auto found = values.find(key);
    if (found == values.end()) return std::nullopt;
    return found->second;
  }
  /// --key's value as a number in [low, high] (ioct/hal/command_line.h), or `fallback` without one.
  double Number(const std::string& key, double fallback, double low, double high) const {
    const auto text = Get(key);
    return text ? UsageOnRefusal([&] { return ioct::hal::ParseNumber("--" + key, *text, low, high); })
                : fallback;
  }
  /// --key's value as an integer in [low, high], or `fallback` without one.
  int Integer(const std::string& key, int fallback, int low, int high) const {
    const auto text = Get(key);
    return text ? UsageOnRefusal([&] { return ioct::hal::ParseInt("--" + key, *text, low, high); })
                : fallback;
  }
};

Arguments Parse(int argc, char** argv) {
  if (argc < 2) throw UsageError("no command");
  Arguments arguments;
  arguments.command = argv[1];
  if (arguments.command != "estimate" && arguments.command != "layers") {
    throw UsageError("unknown command '" + arguments.command + "'; expected estimate or layers");
  }
  static const std::vector<std::string> kKeys = {
      "volume",  "bscan",  "projection-model", "bscan-model",  "engine",      "device",
      "threads", "warmup", "spacing-x-um",     "spacing-y-um", "spacing-z-um", "network-weight"};
  for (int n = 2; n < argc; ++n) {
    const std::string flag = argv[n];
    if (flag == "--json") {
      arguments.json = true;
      continue;
    }
    if (flag.rfind("--", 0) != 0 || std::find(kKeys.begin(), kKeys.end(), flag.substr(2)) == kKeys.end()) {
      throw UsageError("unknown argument '" + flag + "'");
    }
    if (n + 1 >= argc) throw UsageError(flag + " needs a value");
    arguments.values[flag.substr(2)] = argv[++n];
  }
  if (!arguments.Get("volume")) throw UsageError("--volume FILE is required");
  return arguments;
}

ioct::host::SegmenterOptions NetworkOptions(const Arguments& arguments, const std::string& which) {
  ioct::host::SegmenterOptions options;
  const std::string engine = arguments.Get("engine").value_or("opencv");
  if (engine == "opencv") {
    options.engine = ioct::host::SegmenterEngine::kOpenCvDnn;
  } else if (engine == "libtorch") {
    options.engine = ioct::host::SegmenterEngine::kLibTorch;
  } else {
    throw UsageError("--engine " + engine + ": expected opencv or libtorch");
  }
  const std::string device = arguments.Get("device").value_or("cpu");
  if (device == "cpu") {
    options.device = ioct::host::SegmenterDevice::kCpu;
  } else if (device == "cuda") {
    options.device = ioct::host::SegmenterDevice::kCuda;
  } else if (device == "opencl") {
    options.device = ioct::host::SegmenterDevice::kOpenCl;
  } else {
    throw UsageError("--device " + device + ": expected cpu, cuda or opencl");
  }
  options.threads = arguments.Integer("threads", 2, 1, 64);
  const std::string extension = options.engine == ioct::host::SegmenterEngine::kOpenCvDnn ? ".onnx" : ".pt";
  options.model_path =
      arguments.Get(which + "-model").value_or(std::string(IOCT_HOST_MODELS_DIR) + "/" + which + extension);
  return options;
}

json Vector(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

json LineFitJson(const ioct::host::LineFitSummary& s) {
  return {{"stop", ioct::host::LineFitStopName(s.stop)},
          {"converged", s.converged},
          {"iterations", s.iterations},
          {"points", s.point_count},
          {"inliers", s.inlier_count},
          {"residual_rms_um", s.residual_rms_um}};
}

json PoseJson(const NeedlePose& pose) {
  json out;
  out["status"] = ioct::host::PoseCodeName(pose.code);
  if (!pose.ok()) out["message"] = pose.message;
  if (pose.ok()) {
    out["tip_voxel"] = json::array({pose.tip_voxel.i, pose.tip_voxel.j, pose.tip_voxel.k});
    out["p_VN_um"] = Vector(pose.p_VN_um);
    out["p_VN_geometric_um"] = Vector(pose.p_VN_geometric_um);
    out["theta_z_rad"] = pose.theta_z_rad;
    out["theta_y_rad"] = pose.theta_y_rad;
    out["direction_V"] = Vector(pose.direction_V);
    json rotation = json::array();
    for (int r = 0; r < 3; ++r)
      rotation.push_back(json::array({pose.R_VN(r, 0), pose.R_VN(r, 1), pose.R_VN(r, 2)}));
    out["R_VN"] = rotation;
    json covariance = json::array();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) covariance.push_back(pose.tip_covariance_um2(r, c));
    out["tip_covariance_um2"] = covariance;  // 3 x 3 in V, row-major
    out["theta_z_sigma_rad"] = pose.theta_z_sigma_rad;
    out["theta_y_sigma_rad"] = pose.theta_y_sigma_rad;
    out["ilm_depth_at_tip_um"] = pose.ilm_found_at_tip ? json(pose.ilm_depth_at_tip_um) : json(nullptr);
  } else {
    out["tip_voxel"] = nullptr;
    out["p_VN_um"] = nullptr;
    out["theta_z_rad"] = nullptr;
    out["theta_y_rad"] = nullptr;
    out["tip_covariance_um2"] = nullptr;
    out["theta_z_sigma_rad"] = nullptr;
    out["theta_y_sigma_rad"] = nullptr;
  }
  const ioct::host::PoseSummary& s = pose.summary;
  out["summary"] = {{"projection_ok", s.projection_ok},
                    {"bscan_ok", s.bscan_ok},
                    {"projection_points", s.projection_points},
                    {"bscan_points", s.bscan_points},
                    {"projection_fit", LineFitJson(s.projection_fit)},
                    {"bscan_fit", LineFitJson(s.bscan_fit)},
                    {"lost_bscans", s.lost_bscans},
                    {"tip_bscan_span_um", s.tip_bscan_span_um},
                    {"orientation", s.orientation},
                    {"tip_fit", s.tip_fit},
                    {"tip_inserted", s.tip_inserted},
                    {"tip_fit_moved_um", s.tip_fit_moved_um},
                    {"theta_y_from_shaft", s.theta_y_from_shaft},
                    {"tip_fit_footprint_ascans", s.tip_fit_footprint_ascans},
                    {"tip_fit_suppressed_rows", s.tip_fit_suppressed_rows},
                    {"virtual_bscan_columns", s.virtual_bscan_columns}};
  for (const auto& [stage, ms] : pose.timing.Named()) out["timing_ms"][stage] = ms;
  return out;
}

json GeometryJson(const ioct::host::Volume& volume) {
  const ioct::host::VolumeGeometry& g = volume.geometry();
  return {{"ascan_count", g.ascan_count},
          {"bscan_count", g.bscan_count},
          {"samples_per_ascan", g.samples_per_ascan},
          {"spacing_x_um", g.spacing_x_um},
          {"spacing_y_um", g.spacing_y_um},
          {"spacing_z_um", g.spacing_z_um},
          {"lost_bscans", volume.LostBScans()}};
}

void Print(const json& out, bool as_json) {
  if (as_json) {
    std::cout << out.dump() << std::endl;
    return;
  }
  std::cout << out.dump(2) << std::endl;
}

int ReadVolume(const Arguments& arguments, ioct::host::Volume* volume, ioct::host::VolumeFileInfo* info,
               json* out) {
  ioct::host::VolumeReadOptions read;
  read.npz.spacing_x_um = arguments.Number("spacing-x-um", read.npz.spacing_x_um, 1e-3, 1e5);
  read.npz.spacing_y_um = arguments.Number("spacing-y-um", read.npz.spacing_y_um, 1e-3, 1e5);
  read.npz.spacing_z_um = arguments.Number("spacing-z-um", read.npz.spacing_z_um, 1e-3, 1e5);
  const std::string path = *arguments.Get("volume");
  const ioct::host::FileStatus status = ioct::host::ReadVolumeFile(path, read, volume, info);
  if (!status.ok()) {
    (*out)["status"] = std::string("file_") + ioct::host::FileCodeName(status.code());
    (*out)["message"] = status.message();
    return 2;
  }
  // Spacing flags apply to .npz only: the other formats carry their own spacing.
  if (info->format != ioct::host::VolumeFormat::kNpz &&
      (arguments.Get("spacing-x-um") || arguments.Get("spacing-y-um") || arguments.Get("spacing-z-um"))) {
    (*out)["status"] = "usage";
    (*out)["message"] = "spacing flags apply to .npz only; " + path + " carries its own spacing";
    return 2;
  }
  (*out)["volume"] = GeometryJson(*volume);
  (*out)["volume"]["file"] = path;
  (*out)["volume"]["format"] = ioct::host::VolumeFormatName(info->format);
  return 0;
}

int Estimate(const Arguments& arguments) {
  json out;
  ioct::host::Volume volume;
  ioct::host::VolumeFileInfo info;
  const auto read_start = std::chrono::steady_clock::now();
  if (int rc = ReadVolume(arguments, &volume, &info, &out); rc != 0) {
    Print(out, arguments.json);
    return rc;
  }
  const double read_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - read_start).count();
  std::unique_ptr<ioct::host::NeedlePoseEstimator> estimator;
  try {
    estimator = std::make_unique<ioct::host::NeedlePoseEstimator>(
        ioct::host::MakeSegmenter(NetworkOptions(arguments, "projection")),
        ioct::host::MakeBScanClasses(NetworkOptions(arguments, "bscan")));
  } catch (const UsageError&) {
    throw;
  } catch (const std::exception& error) {
    out["status"] = "model_unavailable";
    out["message"] = error.what();
    Print(out, arguments.json);
    return 2;
  }
  NeedlePose pose;
  // Warm-up runs let the engines allocate and initialise; the timing reported is of the last run.
  const int warmup = arguments.Integer("warmup", 1, 0, 100);
  for (int n = 0; n < warmup; ++n) estimator->Estimate(volume, nullptr, &pose);
  estimator->Estimate(volume, nullptr, &pose);
  json result = PoseJson(pose);
  result["volume"] = out["volume"];
  result["robot_pose"] = info.robot_pose.present ? json(info.robot_pose.values) : json(nullptr);
  result["read_ms"] = read_ms;
  result["warmup_runs"] = warmup;
  Print(result, arguments.json);
  return pose.ok() ? 0 : 1;
}

json PixelsOrNull(const std::vector<float>& rows) {
  json out = json::array();
  for (float r : rows) out.push_back(std::isfinite(r) ? json(static_cast<double>(r)) : json(nullptr));
  return out;
}

// Mean |a - b| over the columns where both are finite; null when none.
json MeanAbsoluteDifference(const std::vector<float>& a, const std::vector<float>& b) {
  double sum = 0.0;
  int count = 0;
  for (std::size_t c = 0; c < std::min(a.size(), b.size()); ++c) {
    if (std::isfinite(a[c]) && std::isfinite(b[c])) {
      sum += std::abs(a[c] - b[c]);
      ++count;
    }
  }
  return count > 0 ? json(sum / count) : json(nullptr);
}

int Layers(const Arguments& arguments) {
  json out;
  ioct::host::Volume volume;
  ioct::host::VolumeFileInfo info;
  if (int rc = ReadVolume(arguments, &volume, &info, &out); rc != 0) {
    Print(out, arguments.json);
    return rc;
  }
  const ioct::host::VolumeGeometry& g = volume.geometry();
  const int j = arguments.Integer("bscan", g.bscan_count / 2, 0, g.bscan_count - 1);
  if (!volume.bscan_present(j)) {
    out["status"] = "bscan_lost";
    out["message"] = "B-scan " + std::to_string(j) + " is marked lost in " + *arguments.Get("volume");
    Print(out, arguments.json);
    return 1;
  }
  // The network input: the B-scan as it is in [0, 1] (rows = depth k, columns = A-scans i).
  cv::Mat image(g.samples_per_ascan, g.ascan_count, CV_32F);
  if (info.format == ioct::host::VolumeFormat::kHeidelbergVol) {
    ioct::host::DisplayScaled(info.heidelberg.bscans[static_cast<std::size_t>(j)].reflectivity, &image);
  } else {
    const double scale = volume.sample_type() == ioct::host::SampleType::kUint8 ? 255.0 : 65535.0;
    for (int k = 0; k < g.samples_per_ascan; ++k) {
      float* row = image.ptr<float>(k);
      for (int i = 0; i < g.ascan_count; ++i) row[i] = static_cast<float>(volume.At(i, j, k) / scale);
    }
  }
  std::unique_ptr<ioct::host::Segmenter> network;
  try {
    network = ioct::host::MakeSegmenter(NetworkOptions(arguments, "bscan"));
  } catch (const UsageError&) {
    throw;
  } catch (const std::exception& error) {
    out["status"] = "model_unavailable";
    out["message"] = error.what();
    Print(out, arguments.json);
    return 2;
  }
  ioct::host::SegmentationOutput segmentation;
  const auto start = std::chrono::steady_clock::now();
  const ioct::host::SegmentStatus status = network->Segment(image, &segmentation);
  const double network_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  if (!status.ok) {
    out["status"] = "segmentation_failed";
    out["message"] = status.message;
    Print(out, arguments.json);
    return 1;
  }
  // The surfaces: the network's maps are evidence beside the image's own edges (layer_surfaces.h).
  ioct::host::LayerSurfaceOptions surface_options;
  surface_options.network_weight = arguments.Number("network-weight", surface_options.network_weight, 0.0, 10.0);
  ioct::host::LayerBoundaries boundaries;
  ioct::host::LayerSurfaceSummary summary;
  if (!ioct::host::FindLayerSurfaces(image, {g.spacing_z_um, g.spacing_x_um}, surface_options, &segmentation,
                                     nullptr, &boundaries, &summary)) {
    out["status"] = "layers_not_found";
    out["message"] = summary.message;
    Print(out, arguments.json);
    return 1;
  }
  out["status"] = "ok";
  out["bscan"] = j;
  out["ilm_px"] = PixelsOrNull(boundaries.ilm_px);
  out["rpe_px"] = PixelsOrNull(boundaries.rpe_outer_px);
  out["rpe_inner_px"] = PixelsOrNull(boundaries.rpe_inner_px);
  out["ilm_confidence"] = boundaries.ilm_confidence;
  out["rpe_confidence"] = boundaries.rpe_confidence;
  std::vector<bool> interpolated(boundaries.column_count());
  for (std::size_t c = 0; c < interpolated.size(); ++c) {
    interpolated[c] = boundaries.ilm_interpolated[c] != 0 || boundaries.rpe_interpolated[c] != 0;
  }
  out["interpolated"] = interpolated;
  out["ilm_interpolated"] = std::vector<bool>(boundaries.ilm_interpolated.begin(), boundaries.ilm_interpolated.end());
  out["rpe_interpolated"] = std::vector<bool>(boundaries.rpe_interpolated.begin(), boundaries.rpe_interpolated.end());
  out["summary"] = {{"linear_input", summary.linear_input},
                    {"gradient_noise", summary.gradient_noise},
                    {"valid_columns", summary.valid_columns},
                    {"ilm_seen_columns", summary.ilm_confident},
                    {"ilm_interpolated_columns", summary.ilm_interpolated},
                    {"rpe_seen_columns", summary.rpe_confident},
                    {"rpe_interpolated_columns", summary.rpe_interpolated}};
  out["timing_ms"] = {{"bscan_network", network_ms}, {"surfaces", summary.elapsed_ms}};
  out["network"] = network->description();
  if (info.format == ioct::host::VolumeFormat::kHeidelbergVol) {
    const ioct::host::HeidelbergBScan& device = info.heidelberg.bscans[static_cast<std::size_t>(j)];
    out["device_reference"] = {
        {"ilm_mean_abs_px", MeanAbsoluteDifference(boundaries.ilm_px, device.ilm_px)},
        {"bm_mean_abs_px", MeanAbsoluteDifference(boundaries.rpe_outer_px, device.bm_px)}};
  }
  Print(out, arguments.json);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (const auto tuning = ioct::host::TuneAllocatorForLargeBuffers(); !tuning.applied)
    std::cerr << "ioct-host: warning: " << tuning.message << "\n";
  try {
    const Arguments arguments = Parse(argc, argv);
    return arguments.command == "estimate" ? Estimate(arguments) : Layers(arguments);
  } catch (const UsageError& error) {
    std::cout << json({{"status", "usage"}, {"message", error.what()}}).dump() << std::endl;
    std::cerr << kUsage;
    return 2;
  } catch (const std::exception& error) {
    std::cout << json({{"status", "error"}, {"message", error.what()}}).dump() << std::endl;
    return 2;
  }
}
