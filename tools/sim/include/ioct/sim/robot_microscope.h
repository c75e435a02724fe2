#pragma once
/// @file The simulated microscope of the closed-loop demo: it images the needle where the simulated
/// robot really is. Before each volume it reads the drive simulator's truth file (ioct-drive-sim
/// --truth-file: the TRUE joint positions, unseen positioning error included), places the needle through
/// the hidden mount (the robot base's pose in V and the needle axis in R), renders the volume and streams
/// its B-scans to the host like StreamVolumes. Each B-scan carries the steady-clock time at which the
/// robot was sampled (acquisition_time_ns; CLOCK_MONOTONIC, shared by the processes of one machine), so
/// the host can tell volumes imaged after a motion from those imaged during it.
///
/// Frames and units: R = robot base (a Cartesian stage: x_R, y_R, z_R are the joints carried by the
/// drives `axis_nodes`, the tip at the joint positions); V = the simulator's volume frame, GEOMETRIC
/// depth (scene_parameters.h); um.

#include <Eigen/Geometry>
#include <array>
#include <atomic>
#include <chrono>
#include <nlohmann/json.hpp>
#include <string>

#include "ioct/proto/status.h"
#include "ioct/sim/bscan_streamer.h"
#include "ioct/sim/needle_mount.h"
#include "ioct/sim/scene_parameters.h"

namespace ioct::sim {

/// The robot's true tip p_R (um) from a drive simulator truth file ({"joints": [{"node_id": N,
/// "true_position_um": X}, ...]}). False with `message` saying what was wrong (missing file, bad JSON,
/// a node not in it).
bool ReadRobotTruth(const std::string& path, const std::array<int, 3>& axis_nodes, Eigen::Vector3d* p_R_um,
                    std::string* message);

/// Puts the needle of `scene` at the true tip p_VN = X_VR p_R with the mount's axis; marks it punctured
/// when the tip is more than 5 um below the undeformed ILM of a retina scene.
void PlaceNeedle(const NeedleMount& mount, const Eigen::Vector3d& p_R_true_um, SceneParameters* scene);

/// Options of RunRobotMicroscope. Validate() throws std::invalid_argument naming the field.
struct RobotMicroscopeOptions {
  StreamOptions stream;    ///< endpoint, pacing (rate_hz: B-scans of one volume over 1/rate_hz), drops
  std::string truth_file;  ///< the drive simulator's truth file, required
  /// With the robot at rest (tip moved < 0.01 um since the last volume) a new volume at most this often;
  /// a moving robot is imaged back to back. > 0.
  std::chrono::milliseconds idle_period{1000};
  std::chrono::milliseconds truth_timeout{5000};  ///< give up when the truth file stays unreadable, > 0
  void Validate() const;
};

/// Streams volumes of `scene` (new speckle per volume) with the needle where the truth file says, until
/// `stop` is set or stream.volume_count volumes were sent. Returns the first link failure, or a kInvalid
/// status naming the truth file when it stayed unreadable. Throws only on invalid options.
[[nodiscard]] proto::LinkStatus RunRobotMicroscope(const SceneParameters& scene, const NeedleMount& mount,
                                                   const RobotMicroscopeOptions& options,
                                                   const std::atomic<bool>& stop, StreamSummary* summary);

}  // namespace ioct::sim
