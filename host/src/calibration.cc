#include "ioct/host/calibration.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace ioct::host {

namespace {

// The depth drift's piecewise-linear interpolation: the knot k below time t (clamped to the knots' range)
// and the weight of knot k + 1, so that drift(t) = (1 - w) d[k] + w d[k + 1].
struct DriftWeight {
  int knot = 0;
  double weight = 0.0;
};
DriftWeight Interpolate(double time_s, double start_s, double knot_s, int knots) {
  if (knots < 2) return {};
  const double u = std::clamp((time_s - start_s) / knot_s, 0.0, static_cast<double>(knots - 1));
  const int k = std::min(static_cast<int>(u), knots - 2);
  return {k, u - k};
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

struct Model {
  Eigen::Matrix3d R_VR = Eigen::Matrix3d::Identity();
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  Eigen::Vector3d p_VR = Eigen::Vector3d::Zero();
  Eigen::Vector3d p_EN = Eigen::Vector3d::Zero();
  std::vector<double> drift_um;  // per knot; empty: no drift term
  double drift_start_s = 0.0, drift_knot_s = 1.0;
  Eigen::Vector3d Tip(const CalibrationSample& s) const { return s.p_RN + s.R_RE * p_EN; }
  double Drift(double time_s) const {
    if (drift_um.size() < 2) return 0.0;
    const DriftWeight w = Interpolate(time_s, drift_start_s, drift_knot_s, static_cast<int>(drift_um.size()));
    const auto k = static_cast<std::size_t>(w.knot);
    return (1.0 - w.weight) * drift_um[k] + w.weight * drift_um[k + 1];
  }
  Eigen::Vector3d Map(const CalibrationSample& s) const {
    Eigen::Vector3d p = scale.asDiagonal() * (R_VR * Tip(s)) + p_VR;
    p.z() += Drift(s.time_s);
    return p;
  }
};

double Cost(const Model& model, std::span<const CalibrationSample> samples) {
  double cost = 0.0;
  for (const auto& s : samples) cost += (model.Map(s) - s.p_VN).squaredNorm();
  return cost;
}

// Kabsch/Umeyama without scale on centred points, then per-axis scale by linear least squares.
Model Initialise(std::span<const CalibrationSample> samples, bool fit_scale, const Eigen::Vector3d& c_R,
                 const Eigen::Vector3d& c_V) {
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (const auto& s : samples) H += (s.p_VN - c_V) * (s.p_RN - c_R).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0.0 ? -1.0 : 1.0;
  Model model;
  model.R_VR = svd.matrixU() * D * svd.matrixV().transpose();
  if (fit_scale) {
    Eigen::Vector3d numerator = Eigen::Vector3d::Zero();
    Eigen::Vector3d denominator = Eigen::Vector3d::Zero();
    for (const auto& s : samples) {
      const Eigen::Vector3d rotated = model.R_VR * (s.p_RN - c_R);
      numerator += (s.p_VN - c_V).cwiseProduct(rotated);
      denominator += rotated.cwiseProduct(rotated);
    }
    for (int i = 0; i < 3; ++i) model.scale[i] = denominator[i] > 0.0 ? numerator[i] / denominator[i] : 1.0;
  }
  model.p_VR = c_V - model.scale.asDiagonal() * (model.R_VR * c_R);
  return model;
}

}  // namespace

void CalibrationOptions::Validate() const {
  if (!std::isfinite(depth_drift_knot_s) || depth_drift_knot_s < 0.0) {
    throw std::invalid_argument("CalibrationOptions::Validate: depth_drift_knot_s = " +
                                std::to_string(depth_drift_knot_s) + "; expected 0 (no drift) or finite > 0");
  }
  if (max_iterations < 1 || max_iterations > 1000) {
    throw std::invalid_argument("CalibrationOptions::Validate: max_iterations = " +
                                std::to_string(max_iterations) + "; expected [1, 1000]");
  }
  if (!std::isfinite(step_tolerance) || step_tolerance <= 0.0 || step_tolerance > 1e-2) {
    throw std::invalid_argument("CalibrationOptions::Validate: step_tolerance = " +
                                std::to_string(step_tolerance) + "; expected (0, 1e-2]");
  }
}

const char* CalibrationStopName(CalibrationStop stop) {
  switch (stop) {
    case CalibrationStop::kConverged:
      return "converged";
    case CalibrationStop::kMaxIterations:
      return "max-iterations";
    case CalibrationStop::kTooFewSamples:
      return "too-few-samples";
    case CalibrationStop::kDegenerate:
      return "degenerate";
    case CalibrationStop::kNonFinite:
      return "non-finite";
  }
  return "unknown";
}

Eigen::Affine3d CalibrationResult::T_VR() const {
  Eigen::Affine3d T = Eigen::Affine3d::Identity();
  T.linear() = scale.asDiagonal() * R_VR;
  T.translation() = p_VR;
  return T;
}

Eigen::Affine3d CalibrationResult::T_RV() const { return T_VR().inverse(); }

namespace {
Model ModelOf(const CalibrationResult& result) {
  Model model;
  model.R_VR = result.R_VR;
  model.scale = result.scale;
  model.p_VR = result.p_VR;
  model.p_EN = result.p_EN;
  model.drift_um = result.depth_drift_um;
  model.drift_start_s = result.depth_drift_start_s;
  model.drift_knot_s = result.depth_drift_knot_s > 0.0 ? result.depth_drift_knot_s : 1.0;
  return model;
}
}  // namespace

Eigen::Vector3d CalibrationResult::Map(const CalibrationSample& sample) const {
  return ModelOf(*this).Map(sample);
}

double CalibrationResult::DepthDriftUm(double time_s) const { return ModelOf(*this).Drift(time_s); }

std::string CalibrationResult::Summary() const {
  std::ostringstream out;
  out << "RobotToVolume calibration: " << CalibrationStopName(stop) << " after " << iterations
      << " iterations, " << residuals_um.size() << " samples, RMS residual " << rms_residual_um << " um, max "
      << max_residual_um << " um, scale (" << scale.x() << ", " << scale.y() << ", " << scale.z() << ")";
  if (depth_drift_um.size() >= 2) {
    const auto [low, high] = std::minmax_element(depth_drift_um.begin(), depth_drift_um.end());
    out << ", depth drift " << *low << " to " << *high << " um over " << depth_drift_um.size() << " knots "
        << depth_drift_knot_s << " s apart";
  }
  if (!message.empty()) out << ": " << message;
  return out.str();
}

CalibrationResult FitRobotToVolume(std::span<const CalibrationSample> samples,
                                   const CalibrationOptions& options) {
  options.Validate();
  CalibrationResult result;
  // The drift's knots: every depth_drift_knot_s from the earliest sample to past the latest.
  const bool drift = options.depth_drift_knot_s > 0.0;
  double start_s = 0.0;
  int knots = 0;
  if (drift && !samples.empty()) {
    for (const auto& s : samples) {
      if (!std::isfinite(s.time_s)) {
        result.stop = CalibrationStop::kNonFinite;
        result.message = "a sample holds a non-finite time_s; the depth drift needs every sample's time";
        return result;
      }
    }
    const auto [earliest, latest] = std::minmax_element(
        samples.begin(), samples.end(), [](const auto& a, const auto& b) { return a.time_s < b.time_s; });
    start_s = earliest->time_s;
    knots =
        1 + std::max(1, static_cast<int>(std::ceil((latest->time_s - start_s) / options.depth_drift_knot_s)));
  }
  const std::size_t needed = (options.fit_scale ? 4 : 3) + (options.fit_tip_offset ? 2 : 0) +
                             static_cast<std::size_t>(drift ? knots - 1 : 0);
  if (samples.size() < needed) {
    result.stop = CalibrationStop::kTooFewSamples;
    result.message = std::to_string(samples.size()) + " samples; the " +
                     (options.fit_scale ? "scaled" : "rigid") + " fit needs at least " +
                     std::to_string(needed);
    return result;
  }
  for (const auto& s : samples) {
    if (!s.p_RN.allFinite() || !s.p_VN.allFinite()) {
      result.stop = CalibrationStop::kNonFinite;
      result.message = "a sample holds a non-finite position";
      return result;
    }
  }
  Eigen::Vector3d c_R = Eigen::Vector3d::Zero();
  Eigen::Vector3d c_V = Eigen::Vector3d::Zero();
  for (const auto& s : samples) {
    c_R += s.p_RN;
    c_V += s.p_VN;
  }
  c_R /= static_cast<double>(samples.size());
  c_V /= static_cast<double>(samples.size());
  // Spread of the robot positions: a scaled fit needs all three directions, a rigid one two.
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& s : samples) scatter += (s.p_RN - c_R) * (s.p_RN - c_R).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> spread(scatter);
  const Eigen::Vector3d spread_um = spread.eigenvalues().cwiseMax(0.0).cwiseSqrt();  // ascending
  const int weakest = options.fit_scale ? 0 : 1;
  if (!(spread_um[2] > 0.0) || spread_um[weakest] < 1e-3 * spread_um[2]) {
    result.stop = CalibrationStop::kDegenerate;
    std::ostringstream out;
    out << "robot positions spread (" << spread_um[0] << ", " << spread_um[1] << ", " << spread_um[2]
        << ") um along their principal axes; the " << (options.fit_scale ? "scaled" : "rigid")
        << " fit needs " << (options.fit_scale ? "three" : "two") << " independent directions";
    result.message = out.str();
    return result;
  }

  if (drift) {
    // Every knot after the first needs samples between its neighbours, or its value is not determined.
    std::vector<double> support(static_cast<std::size_t>(knots), 0.0);
    for (const auto& s : samples) {
      const DriftWeight w = Interpolate(s.time_s, start_s, options.depth_drift_knot_s, knots);
      support[static_cast<std::size_t>(w.knot)] += 1.0 - w.weight;
      support[static_cast<std::size_t>(w.knot) + 1] += w.weight;
    }
    for (int k = 1; k < knots; ++k) {
      if (support[static_cast<std::size_t>(k)] < 1e-6) {
        result.stop = CalibrationStop::kDegenerate;
        std::ostringstream out;
        out << "no sample within " << options.depth_drift_knot_s << " s of the depth drift's knot at "
            << (k * options.depth_drift_knot_s)
            << " s after the first sample; use a longer depth_drift_knot_s";
        result.message = out.str();
        return result;
      }
    }
  }

  Model model = Initialise(samples, options.fit_scale, c_R, c_V);
  if (drift) {
    model.drift_um.assign(static_cast<std::size_t>(knots), 0.0);
    model.drift_start_s = start_s;
    model.drift_knot_s = options.depth_drift_knot_s;
  }
  // Parameter layout: rotation increment (3), translation (3), [scale (3)], [tip offset (3)], [drift at
  // knots 1.. (knots - 1)].
  const int scale_column = 6;
  const int offset_column = options.fit_scale ? 9 : 6;
  const int drift_column = offset_column + (options.fit_tip_offset ? 3 : 0);
  const int parameter_count = drift_column + (drift ? knots - 1 : 0);
  double cost = Cost(model, samples);
  double lambda = 1e-3;
  result.stop = CalibrationStop::kMaxIterations;
  for (int iteration = 1; iteration <= options.max_iterations; ++iteration) {
    result.iterations = iteration;
    Eigen::MatrixXd JtJ = Eigen::MatrixXd::Zero(parameter_count, parameter_count);
    Eigen::VectorXd Jtr = Eigen::VectorXd::Zero(parameter_count);
    for (const auto& s : samples) {
      // Parameters (w, t[, s]): R <- R exp([w]x), p_VR <- p_VR + t, scale <- scale + ds.
      Eigen::Matrix<double, 3, Eigen::Dynamic> J(3, parameter_count);
      const Eigen::Vector3d tip = model.Tip(s);
      const Eigen::Vector3d rotated = model.R_VR * tip;
      J.leftCols<3>() = -(model.scale.asDiagonal() * model.R_VR * Skew(tip));
      J.middleCols<3>(3) = Eigen::Matrix3d::Identity();
      if (options.fit_scale) J.middleCols<3>(scale_column) = rotated.asDiagonal();
      if (options.fit_tip_offset)
        J.middleCols<3>(offset_column) = model.scale.asDiagonal() * model.R_VR * s.R_RE;
      if (drift) {
        J.rightCols(knots - 1).setZero();
        const DriftWeight w = Interpolate(s.time_s, start_s, options.depth_drift_knot_s, knots);
        if (w.knot >= 1) J(2, drift_column + w.knot - 1) = 1.0 - w.weight;
        J(2, drift_column + w.knot) = w.weight;
      }
      const Eigen::Vector3d r = model.Map(s) - s.p_VN;
      JtJ += J.transpose() * J;
      Jtr += J.transpose() * r;
    }
    bool improved = false;
    Eigen::VectorXd step;
    for (int attempt = 0; attempt < 20 && !improved; ++attempt) {
      Eigen::MatrixXd damped = JtJ;
      damped.diagonal() += lambda * JtJ.diagonal().cwiseMax(1e-12);
      step = damped.ldlt().solve(-Jtr);
      Model trial = model;
      const Eigen::Vector3d w = step.head<3>();
      if (w.norm() > 0.0)
        trial.R_VR = model.R_VR * Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
      trial.p_VR += step.segment<3>(3);
      if (options.fit_scale) trial.scale += step.segment<3>(scale_column);
      if (options.fit_tip_offset) trial.p_EN += step.segment<3>(offset_column);
      for (int k = 1; drift && k < knots; ++k)
        trial.drift_um[static_cast<std::size_t>(k)] += step[drift_column + k - 1];
      const double trial_cost = Cost(trial, samples);
      if (std::isfinite(trial_cost) && trial_cost <= cost) {
        model = trial;
        cost = trial_cost;
        lambda = std::max(lambda / 10.0, 1e-12);
        improved = true;
      } else {
        lambda *= 10.0;
      }
    }
    // Step relative to the magnitude of the parameters (rotation in rad, scale ~1, translation in um).
    const double relative_step =
        step.head<3>().norm() + step.segment<3>(3).norm() / (1.0 + model.p_VR.norm()) +
        (options.fit_scale ? step.segment<3>(scale_column).norm() : 0.0) +
        (options.fit_tip_offset ? step.segment<3>(offset_column).norm() / (1.0 + model.p_EN.norm()) : 0.0) +
        (drift ? step.tail(knots - 1).norm() / (1.0 + model.p_VR.norm()) : 0.0);
    if (!improved || relative_step < options.step_tolerance) {
      result.stop = CalibrationStop::kConverged;
      break;
    }
  }
  if (!std::isfinite(cost)) {
    result.stop = CalibrationStop::kNonFinite;
    result.message = "the fit diverged to a non-finite residual";
    return result;
  }
  result.R_VR = model.R_VR;
  result.scale = model.scale;
  result.p_VR = model.p_VR;
  result.p_EN = model.p_EN;
  result.depth_drift_um = model.drift_um;
  result.depth_drift_start_s = model.drift_start_s;
  result.depth_drift_knot_s = drift ? options.depth_drift_knot_s : 0.0;
  double sum_squares = 0.0;
  for (const auto& s : samples) {
    const double residual = (model.Map(s) - s.p_VN).norm();
    result.residuals_um.push_back(residual);
    sum_squares += residual * residual;
    result.max_residual_um = std::max(result.max_residual_um, residual);
  }
  result.rms_residual_um = std::sqrt(sum_squares / static_cast<double>(samples.size()));
  return result;
}

}  // namespace ioct::host
