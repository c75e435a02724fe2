#pragma once
/// @file Where the tip error comes from (issue 5): the estimated-minus-true tip decomposed in the TRUE
/// needle frame N and grouped by scene kind, contact state and needle kind.
///
/// Frames and units: V with optical depth, um. The true needle frame uses the optical pitch
/// (theta_y_optical_rad): x_N = d (along the axis towards the tip; positive = the estimate lies beyond
/// the tip), y_N = (-cos theta_z, sin theta_z, 0) (lateral, horizontal), z_N = x_N x y_N (normal to the
/// axis in its vertical plane; positive = below the axis, i.e. deeper for a shallow needle).

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace ioct::eval {

/// Estimated-minus-true tip in N, um.
struct TipErrorComponents {
  double along_um = 0.0;
  double lateral_um = 0.0;
  double normal_um = 0.0;
  double norm_um = 0.0;  ///< |error|, the same as the 3-D tip error
};

/// Decomposes `error_V_um` (estimate - truth, in V) in the frame of a needle with the given true
/// angles (rad). Pure function.
TipErrorComponents DecomposeTipError(const Eigen::Vector3d& error_V_um, double theta_z_rad,
                                     double theta_y_rad);

/// One ok pose's error with the labels it is grouped by.
struct TipErrorRecord {
  std::string scene;          ///< "air" / "tissue"
  std::string contact_state;  ///< "none" / "touching" / "inserted"
  std::string needle_kind;    ///< "metal" / "glass"
  TipErrorComponents error;
  double theta_z_error_deg = 0.0;
  double theta_y_error_deg = 0.0;  ///< signed, estimate - truth (optical pitch)
};

/// Groups "all", "scene=...", "contact=...", "needle=..." with, per component, the median and p95 of
/// |value| and the signed mean (the bias), and the count. JSON object keyed by group name.
nlohmann::json TipErrorBreakdown(const std::vector<TipErrorRecord>& records);

/// The same as a fixed-width text table (one row per group), for people.
std::string TipErrorBreakdownTable(const nlohmann::json& breakdown);

/// q-quantile (0..1, linear interpolation) of `values`; NaN when empty.
double Quantile(std::vector<double> values, double q);

}  // namespace ioct::eval
