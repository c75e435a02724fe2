#include "ioct/host/calibration.h"

#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <filesystem>
#include <limits>
#include <numbers>
#include <queue>
#include <random>
#include <stdexcept>
#include <vector>

#include "ioct/host/npz_reader.h"
#include "test_skip.h"

namespace ioct::host {
namespace {

struct Truth {
  Eigen::Matrix3d R_VR;
  Eigen::Vector3d scale;
  Eigen::Vector3d p_VR;
  Eigen::Vector3d Map(const Eigen::Vector3d& p_R) const { return scale.asDiagonal() * (R_VR * p_R) + p_VR; }
};

Truth RandomTruth(std::mt19937* rng) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::uniform_real_distribution<double> scale(0.7, 1.4);
  const Eigen::Vector3d axis = Eigen::Vector3d(unit(*rng), unit(*rng), unit(*rng)).normalized();
  return {Eigen::AngleAxisd(3.0 * unit(*rng), axis).toRotationMatrix(),
          {scale(*rng), scale(*rng), scale(*rng)},
          {1000.0 * unit(*rng), 1000.0 * unit(*rng), 1000.0 * unit(*rng)}};
}

std::vector<CalibrationSample> Samples(const Truth& truth, int count, double noise_um, std::mt19937* rng) {
  std::uniform_real_distribution<double> position(-500.0, 500.0);
  std::normal_distribution<double> noise(0.0, noise_um);
  std::vector<CalibrationSample> samples;
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector3d p_R(position(*rng), position(*rng), position(*rng));
    const Eigen::Vector3d n(noise(*rng), noise(*rng), noise(*rng));
    samples.push_back({p_R, truth.Map(p_R) + n});
  }
  return samples;
}

// An OCT depth drift over an 8-hour recording: a slow ramp down, then a step up (as after a restart).
double DriftUm(double time_s) {
  const double hours = time_s / 3600.0;
  return hours < 5.0 ? -12.0 * hours : -60.0 + 80.0 + 4.0 * (hours - 5.0);
}

std::vector<CalibrationSample> DriftingSamples(const Truth& truth, int count, double noise_um,
                                               std::mt19937* rng) {
  std::vector<CalibrationSample> samples = Samples(truth, count, noise_um, rng);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    samples[i].time_s = 8.0 * 3600.0 * static_cast<double>(i) / static_cast<double>(samples.size() - 1);
    samples[i].p_VN.z() += DriftUm(samples[i].time_s);
  }
  return samples;
}

TEST_CASE("FitRobotToVolume follows a depth drift in time that the rigid fit leaves in its residual") {
  std::mt19937 rng(23);
  const Truth truth = RandomTruth(&rng);
  const auto samples = DriftingSamples(truth, 400, 3.0, &rng);
  const CalibrationResult plain = FitRobotToVolume(samples);
  REQUIRE_MESSAGE(plain.ok(), plain.Summary());
  CHECK(plain.rms_residual_um > 15.0);
  CHECK(plain.depth_drift_um.empty());
  CalibrationOptions options;
  options.depth_drift_knot_s = 1800.0;
  const CalibrationResult drift = FitRobotToVolume(samples, options);
  REQUIRE_MESSAGE(drift.ok(), drift.Summary());
  CHECK(drift.depth_drift_um.size() == 17);  // 8 h at 0.5 h, both ends
  CHECK(drift.depth_drift_um.front() == 0.0);
  // Noise of 3 um per axis: ~5.2 um in 3-D, plus the step smeared over one knot interval.
  CHECK(drift.rms_residual_um < 10.0);
  CHECK(drift.rms_residual_um < 0.5 * plain.rms_residual_um);
  CHECK((drift.scale - truth.scale).norm() < 1e-2);
  // The drift relative to its start, away from the step's knot interval (4.5-5 h) and its neighbours.
  for (const double hours : {1.0, 2.5, 3.5, 6.0, 7.5}) {
    CAPTURE(hours);
    const double expected = DriftUm(hours * 3600.0) - DriftUm(0.0);
    CHECK(std::abs(drift.DepthDriftUm(hours * 3600.0) - expected) < 3.0);
  }
  // Outside the fitted time range the drift holds its end value.
  CHECK(drift.DepthDriftUm(-3600.0) == doctest::Approx(drift.DepthDriftUm(0.0)));
  CHECK(drift.DepthDriftUm(20.0 * 3600.0) == doctest::Approx(drift.DepthDriftUm(8.0 * 3600.0)));
  CHECK(drift.Summary().find("depth drift") != std::string::npos);
}

TEST_CASE("FitRobotToVolume's depth drift refuses knots without samples and non-finite times") {
  std::mt19937 rng(29);
  const Truth truth = RandomTruth(&rng);
  auto samples = DriftingSamples(truth, 400, 1.0, &rng);
  // A pause in the recording from 2 h to 4 h: the knot at 3 h has no sample within half an hour.
  std::erase_if(
      samples, [](const CalibrationSample& s) { return s.time_s > 2.0 * 3600.0 && s.time_s < 4.0 * 3600.0; });
  CalibrationOptions options;
  options.depth_drift_knot_s = 1800.0;
  const CalibrationResult sparse = FitRobotToVolume(samples, options);
  CHECK(sparse.stop == CalibrationStop::kDegenerate);
  CHECK(sparse.message.find("depth_drift_knot_s") != std::string::npos);
  options.depth_drift_knot_s = 7200.0;  // knots at 0, 2, 4, 6 and 8 h: all have samples near them
  CHECK(FitRobotToVolume(samples, options).ok());
  samples[3].time_s = std::numeric_limits<double>::quiet_NaN();
  CHECK(FitRobotToVolume(samples, options).stop == CalibrationStop::kNonFinite);
  options.depth_drift_knot_s = -1.0;
  CHECK_THROWS_AS((void)FitRobotToVolume(samples, options), std::invalid_argument);
}

TEST_CASE("FitRobotToVolume recovers rotation, per-axis scale and translation from exact samples") {
  std::mt19937 rng(42);
  for (int trial = 0; trial < 50; ++trial) {
    const Truth truth = RandomTruth(&rng);
    const auto samples = Samples(truth, 6, 0.0, &rng);
    const CalibrationResult result = FitRobotToVolume(samples);
    REQUIRE_MESSAGE(result.ok(), result.Summary());
    CHECK((result.R_VR - truth.R_VR).norm() < 1e-6);
    CHECK((result.scale - truth.scale).norm() < 1e-6);
    CHECK((result.p_VR - truth.p_VR).norm() < 1e-3);
    CHECK(result.max_residual_um < 1e-4);
  }
}

TEST_CASE("FitRobotToVolume residuals match the tip noise and predictions beat it") {
  std::mt19937 rng(5);
  const Truth truth = RandomTruth(&rng);
  const double noise_um = 3.0;
  const auto samples = Samples(truth, 40, noise_um, &rng);
  const CalibrationResult result = FitRobotToVolume(samples);
  REQUIRE(result.ok());
  // RMS of a 3-D isotropic residual is sqrt(3) sigma, less the fitted degrees of freedom.
  CHECK(result.rms_residual_um > 0.7 * std::sqrt(3.0) * noise_um);
  CHECK(result.rms_residual_um < 1.2 * std::sqrt(3.0) * noise_um);
  CHECK(result.residuals_um.size() == samples.size());
  // The fitted map predicts noise-free points better than a single measurement does.
  const Eigen::Affine3d T_VR = result.T_VR();
  for (const Eigen::Vector3d& p_R : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(300, -200, 100)}) {
    CHECK((T_VR * p_R - truth.Map(p_R)).norm() < 2.0 * noise_um);
    CHECK((result.T_RV() * (T_VR * p_R) - p_R).norm() < 1e-6);
  }
}

TEST_CASE("FitRobotToVolume rigid mode keeps unit scale and needs only three points") {
  std::mt19937 rng(9);
  Truth truth = RandomTruth(&rng);
  truth.scale = Eigen::Vector3d::Ones();
  const auto samples = Samples(truth, 3, 0.0, &rng);
  CalibrationOptions rigid;
  rigid.fit_scale = false;
  const CalibrationResult result = FitRobotToVolume(samples, rigid);
  REQUIRE_MESSAGE(result.ok(), result.Summary());
  CHECK(result.scale == Eigen::Vector3d::Ones());
  CHECK((result.R_VR - truth.R_VR).norm() < 1e-6);
  CHECK(FitRobotToVolume(samples).stop == CalibrationStop::kTooFewSamples);
}

TEST_CASE("FitRobotToVolume refuses collinear or coplanar robot motions for a scaled fit") {
  std::vector<CalibrationSample> line;
  for (int i = 0; i < 6; ++i) line.push_back({{100.0 * i, 0, 0}, {0, 100.0 * i, 5}});
  CHECK(FitRobotToVolume(line).stop == CalibrationStop::kDegenerate);
  CalibrationOptions rigid;
  rigid.fit_scale = false;
  CHECK(FitRobotToVolume(line, rigid).stop == CalibrationStop::kDegenerate);
  std::vector<CalibrationSample> plane;
  for (int i = 0; i < 6; ++i) plane.push_back({{100.0 * (i % 2), 100.0 * (i / 2), 0}, {0, 0, 0}});
  const CalibrationResult result = FitRobotToVolume(plane);
  CHECK(result.stop == CalibrationStop::kDegenerate);
  CHECK(result.message.find("three independent directions") != std::string::npos);
  plane[2].p_VN.x() = std::nan("");
  CHECK(FitRobotToVolume(plane).stop == CalibrationStop::kNonFinite);
}

TEST_CASE("CalibrationOptions rejects out-of-range iteration counts") {
  CalibrationOptions options;
  options.max_iterations = 0;
  CHECK_THROWS_AS(options.Validate(), std::invalid_argument);
  options = CalibrationOptions();
  options.step_tolerance = 1.0;
  CHECK_THROWS_AS(options.Validate(), std::invalid_argument);
}

// Reference tip estimate for the real needle volumes, independent of the vision pipeline: the largest
// connected set of bright voxels below the surface artefact, its principal axis pointing deeper, and the
// mean of the 1 % of its voxels furthest along that axis.
Eigen::Vector3d BrightestBlobTip(const Volume& volume) {
  const VolumeGeometry& g = volume.geometry();
  const int X = g.ascan_count, Y = g.bscan_count, Z = g.samples_per_ascan;
  auto index = [&](int i, int j, int k) { return static_cast<std::size_t>((j * X + i) * Z + k); };
  std::vector<int> label(g.voxel_count(), 0);  // -1 bright and unlabelled, 0 dark, > 0 component
  for (int j = 0; j < Y; ++j)
    for (int i = 0; i < X; ++i)
      for (int k = 40; k < Z; ++k)
        if (volume.At(i, j, k) >= 200.0) label[index(i, j, k)] = -1;
  int best = 0, best_count = 0, current = 0;
  for (int j = 0; j < Y; ++j) {
    for (int i = 0; i < X; ++i) {
      for (int k = 0; k < Z; ++k) {
        if (label[index(i, j, k)] != -1) continue;
        ++current;
        int count = 0;
        std::queue<std::array<int, 3>> queue;
        queue.push({i, j, k});
        label[index(i, j, k)] = current;
        while (!queue.empty()) {
          const auto [a, b, c] = queue.front();
          queue.pop();
          ++count;
          for (int da = -1; da <= 1; ++da)
            for (int db = -1; db <= 1; ++db)
              for (int dc = -2; dc <= 2; ++dc) {
                const int a2 = a + da, b2 = b + db, c2 = c + dc;
                if (a2 < 0 || b2 < 0 || c2 < 0 || a2 >= X || b2 >= Y || c2 >= Z) continue;
                if (label[index(a2, b2, c2)] != -1) continue;
                label[index(a2, b2, c2)] = current;
                queue.push({a2, b2, c2});
              }
        }
        if (count > best_count) {
          best_count = count;
          best = current;
        }
      }
    }
  }
  std::vector<Eigen::Vector3d> points;
  for (int j = 0; j < Y; ++j)
    for (int i = 0; i < X; ++i)
      for (int k = 0; k < Z; ++k)
        if (label[index(i, j, k)] == best)
          points.push_back(
              g.PointFromVoxel({static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)}));
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : points) centroid += p;
  centroid /= static_cast<double>(points.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& p : points) scatter += (p - centroid) * (p - centroid).transpose();
  Eigen::Vector3d axis = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvectors().col(2);
  if (axis.z() < 0.0) axis = -axis;
  std::vector<double> along;
  for (const auto& p : points) along.push_back((p - centroid).dot(axis));
  std::vector<double> sorted = along;
  std::sort(sorted.begin(), sorted.end());
  const double threshold = sorted[sorted.size() * 99 / 100];
  Eigen::Vector3d tip = Eigen::Vector3d::Zero();
  int tip_count = 0;
  for (std::size_t n = 0; n < points.size(); ++n) {
    if (along[n] < threshold) continue;
    tip += points[n];
    ++tip_count;
  }
  return tip / tip_count;
}

TEST_CASE("FitRobotToVolume explains the tip motion of the real hexapod needle volumes") {
  const std::filesystem::path folder = test::DataDir() / "laves_needle_oct" / "volumes";
  if (!test::PresentOrSkip({folder}, "the real hexapod needle volumes")) return;
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  REQUIRE(files.size() >= 6);
  std::vector<CalibrationSample> samples;
  for (const auto& file : files) {
    Volume volume;
    NeedleRobotPose pose;
    const FileStatus status = ReadNeedleVolumeNpz(file.string(), {}, &volume, &pose);
    REQUIRE_MESSAGE(status.ok(), status.message());
    REQUIRE(pose.present);
    // PI hexapod pose: translations in mm, rotations U, V, W in degrees about fixed X, Y, Z.
    const double kDegree = std::numbers::pi / 180.0;
    const Eigen::Matrix3d R_RE = (Eigen::AngleAxisd(pose.values[5] * kDegree, Eigen::Vector3d::UnitZ()) *
                                  Eigen::AngleAxisd(pose.values[4] * kDegree, Eigen::Vector3d::UnitY()) *
                                  Eigen::AngleAxisd(pose.values[3] * kDegree, Eigen::Vector3d::UnitX()))
                                     .toRotationMatrix();
    const Eigen::Vector3d p_RE(pose.values[0] * 1000.0, pose.values[1] * 1000.0, pose.values[2] * 1000.0);
    samples.push_back({p_RE, BrightestBlobTip(volume), R_RE});
  }
  CalibrationOptions translation_only;
  translation_only.fit_scale = false;
  const CalibrationResult rigid = FitRobotToVolume(samples, translation_only);
  CalibrationOptions full;
  full.fit_tip_offset = true;
  const CalibrationResult result = FitRobotToVolume(samples, full);
  MESSAGE(rigid.Summary());
  MESSAGE(result.Summary() << ", p_EN (" << result.p_EN.transpose() << ") um");
  REQUIRE(rigid.ok());
  REQUIRE(result.ok());
  // Measured 2026-12-14: rigid translation-only fit 167 um RMS; with scale and tip offset 50 um RMS,
  // 83 um max, at a lateral voxel pitch of 47 um. Bounds leave room for a different tip estimate.
  CHECK(result.rms_residual_um < 0.6 * rigid.rms_residual_um);
  CHECK(result.rms_residual_um < 80.0);
  CHECK(result.max_residual_um < 150.0);
  CHECK((result.scale.array() > 0.3).all());
  CHECK((result.scale.array() < 1.5).all());
}

TEST_CASE("FitRobotToVolume recovers the end-effector tip offset when the robot also rotates") {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const Truth truth = RandomTruth(&rng);
  const Eigen::Vector3d p_EN(300.0, -2000.0, 800.0);
  std::vector<CalibrationSample> samples;
  for (int i = 0; i < 12; ++i) {
    const Eigen::Vector3d p_RE(500.0 * unit(rng), 500.0 * unit(rng), 500.0 * unit(rng));
    const Eigen::Vector3d axis = Eigen::Vector3d(unit(rng), unit(rng), unit(rng)).normalized();
    const Eigen::Matrix3d R_RE = Eigen::AngleAxisd(0.15 * unit(rng), axis).toRotationMatrix();
    samples.push_back({p_RE, truth.Map(p_RE + R_RE * p_EN), R_RE});
  }
  CalibrationOptions options;
  options.fit_tip_offset = true;
  options.max_iterations = 200;
  const CalibrationResult result = FitRobotToVolume(samples, options);
  REQUIRE_MESSAGE(result.ok(), result.Summary());
  CHECK(result.max_residual_um < 1e-3);
  CHECK((result.p_EN - p_EN).norm() < 1e-2);
  CHECK((result.scale - truth.scale).norm() < 1e-6);
}

}  // namespace
}  // namespace ioct::host
