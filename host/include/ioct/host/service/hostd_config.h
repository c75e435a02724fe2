#pragma once
/// @file The configuration of ioct-hostd (issue 13): a JSON file whose keys each carry their unit. Every
/// key is checked before anything starts: an unknown key, a value of the wrong type or outside its range
/// is refused with the key's full name, the value found and what is accepted, e.g.
///   "replay.rate_hz: -1 is out of range; accepted: a number in (0, 1000]".
/// The keys, their units and defaults: docs/host_service.md, section "ioct-hostd"; an example that the
/// tests load: host/service/examples/hostd_replay.json.
///
/// Relative paths in the file (models, key file, replay, log) are taken relative to the directory of the
/// config file, so a config and its files can move together.

#include <Eigen/Core>
#include <chrono>
#include <cstddef>
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>

#include "ioct/host/layer_probe.h"
#include "ioct/host/needle_pose.h"
#include "ioct/host/refraction.h"
#include "ioct/host/segmenter.h"
#include "ioct/host/service/navigation_options.h"
#include "ioct/proto/approval_token.h"

namespace ioct::host::service {

/// A live microscope streaming B-scans to the host (bscan.proto).
struct MicroscopeConfig {
  std::string endpoint;  ///< where the host listens for it, "tcp:HOST:PORT" or "unix:PATH"
  std::chrono::milliseconds volume_timeout{5000};  ///< `volume_timeout_ms`: no volume within this is a fault
  /// `assembly_timeout_ms`: a volume whose B-scans stop coming is handed out (its missing B-scans marked
  /// lost) this long after its first one arrived.
  std::chrono::milliseconds assembly_timeout{3000};
};

/// The motion controller (motion.proto).
struct ControllerConfig {
  std::string endpoint;  ///< the controller's listening endpoint
  std::chrono::milliseconds connect_timeout{2000};  ///< `connect_timeout_ms`: Hello exchange included
  /// `motion_timeout_ms`: a plan's motion must end this long after it was sent.
  std::chrono::milliseconds motion_timeout{120000};
};

/// The two segmentation networks, as ioct-host takes them (--projection-model, --bscan-model, --engine,
/// --device, --threads).
struct ModelsConfig {
  std::string projection_model;  ///< .onnx (OpenCV DNN) or .pt (libtorch); default: the repository's models
  std::string bscan_model;       ///< a model file or "classical" (intensity_bscan_classifier.h)
  SegmenterEngine engine = SegmenterEngine::kOpenCvDnn;
  SegmenterDevice device = SegmenterDevice::kCpu;
  int threads = 2;                ///< CPU threads for inference and the projection, [1, 64]
  bool fit_tip_in_volume = true;  ///< the 3-D tip fit in the raw intensities (needle_tip_fit.h)
  /// The options of the projection network (model_path = projection_model).
  SegmenterOptions ProjectionOptions() const;
  /// The options of the B-scan classes' source (model_path = bscan_model).
  SegmenterOptions BScanOptions() const;
  /// The pose estimator these models give, as `ioct-host estimate` builds it. Throws std::invalid_argument
  /// ("models: " and the loader's reason) when a model cannot be loaded.
  std::unique_ptr<ioct::host::NeedlePoseEstimator> MakePoseEstimator() const;
  /// The navigation's layer probe on its own instance of the B-scan classes' source (the planner's
  /// second virtual B-scan). Throws std::invalid_argument as MakePoseEstimator does.
  std::unique_ptr<ioct::host::LayerProbe> MakeLayerProbe() const;
};

/// How a navigation plans, checks and verifies (navigation_options.h), as the config's `navigation`
/// section and the demo's command line give it; the rest of NavigationOptions keeps its defaults.
struct NavigationConfig {
  /// `refraction_index_above_ilm`, `refraction_index_tissue`: [1, 3] (open sky: 1.0 above the ILM).
  ioct::host::RefractionOptions refraction;
  bool require_subretinal_target = true;  ///< the target must lie between the ILM and the RPE (tissue)
  double correction_threshold_um = 5.0;   ///< `correction_threshold_um`, [0, 1000]
  bool staged = true;                     ///< stop at J and plan t_B again there
  bool stop_before_contact = true;        ///< stop again before the needle meets the ILM
  bool fuse_odometry = true;              ///< verification fuses the carried estimate
  int volumes_at_rest = 3;                ///< fused at each stop and at verification, [1, 9]
  /// The navigation's options with these settings and `tip_offset_N_um` (the registration's
  /// calibration). Throws std::invalid_argument (NavigationOptions::Validate) when they are invalid.
  NavigationOptions Options(const Eigen::Vector3d& tip_offset_N_um) const;
};

/// How volume points map to the robot.
struct RegistrationConfig {
  enum class Method { kOnline };  ///< registration.h: rotation from each pose, anchored at the measured tip
  Method method = Method::kOnline;
  /// The needle tip's offset in the needle frame N from the point the robot reports (a calibration's
  /// result), um: `tip_offset_N_um` [x, y, z], each |.| <= 5000.
  Eigen::Vector3d tip_offset_N_um = Eigen::Vector3d::Zero();
};

/// The surgeon's approval: the key shared with the controller (approval_token.h).
struct ApprovalConfig {
  std::string key_file;  ///< hex key file, mode 0600 (ApprovalKey::FromFile); required with a controller
  /// `validity_ms`: how long an approval lasts on the controller's clock.
  std::chrono::milliseconds validity{10000};
  /// The key from key_file (ApprovalKey::FromFile's checks); throws std::invalid_argument naming
  /// approval.key_file and what was wrong.
  ioct::proto::ApprovalKey LoadKey() const;
};

/// The operator API's listening side (operator_server.h).
struct OperatorConfig {
  std::string listen = "tcp:127.0.0.1:7320";    ///< endpoint the operator clients connect to
  int max_clients = 4;                          ///< connected clients at once, [1, 64]
  std::chrono::milliseconds state_period{500};  ///< `state_period_ms`: state resent at least this often
  /// `target_timeout_ms`: a navigation waits this long for the operator's select_target, then aborts.
  std::chrono::milliseconds target_timeout{600000};
  /// `approval_timeout_ms`: a plan waits this long for approve_plan / reject_plan, then counts as rejected.
  std::chrono::milliseconds approval_timeout{300000};
};

/// Recorded volumes served instead of a microscope (volume_replay.h).
struct ReplayConfig {
  std::string path;      ///< a volume file or a directory of them (.nrrd/.nhdr, .npz, .vol)
  double rate_hz = 2.0;  ///< volumes per second, (0, 1000]
  bool once = false;     ///< play the files once, then stop serving volumes (the service goes on)
};

/// The 3D Slicer bridge over OpenIGTLink (igtl_bridge.h, docs/slicer.md).
struct IgtlConfig {
  std::string listen;        ///< "tcp:HOST:PORT" (port 0: any free port, logged)
  int max_clients = 4;       ///< connected clients at once, [1, 64]
  int image_downsample = 1;  ///< IMAGE downsampling factor per axis, [1, 16]
  int send_queue_mib = 512;  ///< `send_queue_mib`: unsent bytes per client before it is dropped, [1, 16384]
  std::vector<std::string>
      string_commands;  ///< STRING commands taken: of "abort", "reject_plan", "approve_plan"
};

/// Where the log goes besides stderr.
struct LogConfig {
  std::string file;  ///< appended to; empty: stderr only
};

/// The whole configuration. Exactly one volume source: `microscope` or `replay` (the command line's
/// --replay sets or overrides `replay`).
struct HostdConfig {
  std::optional<MicroscopeConfig> microscope;
  std::optional<ControllerConfig> controller;
  ModelsConfig models;
  NavigationConfig navigation;
  RegistrationConfig registration;
  ApprovalConfig approval;
  OperatorConfig operator_api;
  std::optional<ReplayConfig> replay;
  std::optional<IgtlConfig> igtl;  ///< absent: no OpenIGTLink server (the command line's --igtl sets it)
  LogConfig log;

  /// Checks what spans keys: a volume source, the approval key with a controller. Throws
  /// std::invalid_argument naming the keys.
  void Validate() const;
};

/// Parses a configuration document. `base_directory`: what relative paths are relative to (the config
/// file's directory; "" leaves them as they are). Throws std::invalid_argument naming the key, the value
/// and the accepted range for the first error found. Does not open any of the files it names, and does
/// not call HostdConfig::Validate() (the command line may still add the replay).
HostdConfig ParseHostdConfig(const nlohmann::json& document, const std::string& base_directory);

/// Reads and parses `path` (ParseHostdConfig with the file's directory). Throws std::invalid_argument
/// for an unreadable file, a JSON syntax error (with its position) or an invalid key, each naming `path`.
HostdConfig LoadHostdConfig(const std::string& path);

}  // namespace ioct::host::service
