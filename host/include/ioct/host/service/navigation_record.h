#pragma once
/// @file What the host service knows after one navigation (navigation_session.h): how it ended, what it
/// measured at verification, the corrective-step decision, the staged re-plans, the positions to retract
/// through, the workflow log and the timing. No ground truth: a demo's scoring adds that itself, through
/// the session's NavigationObserver.
///
/// Frames and units: V = volume frame (optical depth); G = the host's geometric frame (its refraction
/// model applied to V); R = robot base (measured by the encoders). um, ms.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "ioct/host/needle_pose.h"

namespace ioct::host::service {

/// Milliseconds per workflow step of one navigation (first pass; the correction adds to verify).
struct NavigationTiming {
  double acquire_ms = 0.0;    ///< waiting for a volume imaged after the motion (not a host step)
  double pose_ms = 0.0;       ///< host: 5-DoF pose of the first volume
  double planning_ms = 0.0;   ///< host: second virtual B-scan, registration, plan, safety
  double execution_ms = 0.0;  ///< robot: from sending the plan to the end of its motion
  double verify_ms = 0.0;     ///< host: pose of the re-acquired volume (and correction planning)
  double replan_ms = 0.0;     ///< staged execution, at each stop: re-acquire, pose, re-plan
  /// The first pose's stages (projection, networks, fits; needle_pose.h).
  ioct::host::PoseTiming pose_stages;
  /// Planning's parts: the layers through the target (second virtual B-scan and its neighbours, the
  /// surfaces), the trajectory (registration, refraction, the two-part plan) and the safety checks.
  double planning_layers_ms = 0.0;
  double planning_plan_ms = 0.0;
  double planning_safety_ms = 0.0;
};

/// One navigation as the host saw it.
struct NavigationRecord {
  bool ok = false;        ///< it reached verification's decision (a corrective step may still have failed)
  std::string failure;    ///< why it did not ("" when ok)
  bool verified = false;  ///< the tip was measured at verification (the fields below are set)
  /// Verification: the tip after any fusion, G, and the planned target, G.
  Eigen::Vector3d verified_tip_G_um = Eigen::Vector3d::Zero();
  Eigen::Vector3d planned_target_G_um = Eigen::Vector3d::Zero();
  double estimated_error_um = -1.0;  ///< what the host measured before deciding on the correction
  std::string correction_verdict;    ///< CorrectionVerdictName of that decision ("" before verification)
  double correction_significance_chi2 = -1.0;  ///< CorrectionDecision::significance_chi2
  double correction_measurement_chi2 = -1.0;   ///< CorrectionDecision::measurement_significance_chi2
  bool verify_tip_inserted = false;            ///< the verified tip lay inside the retina
  double correction_consistency_chi2 = -1.0;   ///< verification vs carried estimate; < 0: not tested
  /// Largest standard deviation (sqrt of the covariance's largest eigenvalue) of the tip at verification,
  /// after any fusion, um: what the host believed about its own measurement.
  double verify_tip_sigma_um = -1.0;
  bool corrected = false;  ///< the corrective step was executed
  bool replanned = false;  ///< staged execution: t_B was planned again at J (false: the first plan's t_B)
  bool replanned_before_contact = false;  ///< staged: the insertion was planned again before contact
  /// Robot positions (measured, R) to retract through, last first: the start and the end of t_A.
  std::vector<Eigen::Vector3d> retract_R_um;
  /// Ids of the plans sent to the robot, in order (each approved and signed once).
  std::vector<std::uint64_t> plans_sent;
  std::vector<std::string> aborts_sent;  ///< reasons of the Aborts sent to the robot
  std::vector<std::string> log;          ///< workflow transitions and the session's notes
  NavigationTiming timing;
};

}  // namespace ioct::host::service
