#include "ioct/host/needle_pose.h"

#include <doctest/doctest.h>

#include <Eigen/LU>
#include <cmath>
#include <cstdlib>
#include <numbers>

#include "allocation_guard.h"
#include "synthetic_needle_volume.h"
#include "test_segmenters.h"

namespace ioct::host {
namespace {

using testing::RenderSyntheticNeedle;
using testing::SyntheticNeedle;

NeedlePoseEstimator MakeEstimator(NeedlePoseOptions options = {}) {
  return NeedlePoseEstimator(std::make_unique<testing::ShadowThresholdSegmenter>(0.37f, cv::Size(256, 128)),
                             std::make_unique<testing::IntensityBandSegmenter>(cv::Size(256, 256)), options);
}

double AngleDifference(double a, double b) { return std::abs(std::remainder(a - b, 2.0 * std::numbers::pi)); }

// The synthetic needle's front is a hemisphere and its tip the innermost point on the axis, on the
// underside. The 3-D tip fit (needle_tip_fit.h) measures the front of the footprint at its top surface,
// which for a round front lies up to one radius above that point: the check allows `xy_um` horizontally
// and, in depth, from one radius above to 5 um below.
void CheckTipOfRoundNeedle(const Eigen::Vector3d& estimate, const Eigen::Vector3d& tip, double xy_um) {
  const double radius_um = SyntheticNeedle{}.radius_um;
  const double horizontal = (estimate - tip).head<2>().norm(), depth = estimate.z() - tip.z();
  CAPTURE(horizontal);
  CAPTURE(depth);
  CHECK(horizontal < xy_um);
  CHECK(depth > -radius_um - 5.0);
  CHECK(depth < 5.0);
}

TEST_CASE("RotationVNFromAngles maps the needle's x axis to the documented axis d") {
  for (double theta_z : {-2.5, -0.4, 0.0, 0.7, 3.0}) {
    for (double theta_y : {-0.5, 0.0, 0.3, 1.2}) {
      const Eigen::Matrix3d R_VN = RotationVNFromAngles(theta_z, theta_y);
      CHECK((R_VN * Eigen::Vector3d::UnitX() - NeedleAxisFromAngles(theta_z, theta_y)).norm() < 1e-12);
      CHECK((R_VN.transpose() * R_VN - Eigen::Matrix3d::Identity()).norm() < 1e-12);
      CHECK(R_VN.determinant() == doctest::Approx(1.0));
      const Eigen::Vector3d y_N = R_VN * Eigen::Vector3d::UnitY();
      CHECK((y_N - Eigen::Vector3d(-std::cos(theta_z), std::sin(theta_z), 0.0)).norm() < 1e-12);
    }
  }
}

TEST_CASE("NeedlePoseEstimator recovers a known needle's tip and angles in synthetic volumes") {
  struct Case {
    Eigen::Vector3d tip;
    double theta_z, theta_y;
  };
  const Case cases[] = {
      {{700.0, 600.0, 600.0}, 0.3, 0.25},   // enters through the y = 0 edge
      {{600.0, 500.0, 700.0}, 2.0, 0.15},   // from the far-y / low-x side
      {{800.0, 700.0, 650.0}, -1.3, 0.35},  // from +x
      {{500.0, 600.0, 550.0}, 1.57, 0.05},  // almost horizontal, along +x
  };
  NeedlePoseEstimator estimator = MakeEstimator();
  Volume volume;
  NeedlePose pose;
  for (const Case& c : cases) {
    CAPTURE(c.theta_z);
    RenderSyntheticNeedle({.p_VN_um = c.tip, .theta_z_rad = c.theta_z, .theta_y_rad = c.theta_y}, &volume);
    estimator.Estimate(volume, nullptr, &pose);
    INFO(PoseCodeName(pose.code), ": ", pose.message);
    REQUIRE(pose.ok());
    CheckTipOfRoundNeedle(pose.p_VN_um, c.tip, 20.0);
    CHECK(AngleDifference(pose.theta_z_rad, c.theta_z) < 1.0 * std::numbers::pi / 180.0);
    CHECK(std::abs(pose.theta_y_rad - c.theta_y) < 1.5 * std::numbers::pi / 180.0);
    CHECK(pose.summary.projection_fit.converged);
    CHECK(pose.summary.bscan_fit.inlier_count > 10);
    CHECK(pose.tip_voxel.k == doctest::Approx(pose.p_VN_um.z() / 4.0));
    // Layers along the slice: ILM and RPE found where the needle does not shadow them.
    REQUIRE(pose.ilm_found_at_tip);
    CHECK(pose.ilm_depth_at_tip_um == doctest::Approx(testing::kIlmDepthUm).epsilon(0.02));
    // Refraction below the ILM (n = 1.38, air above).
    CHECK(pose.p_VN_geometric_um.z() ==
          doctest::Approx(testing::kIlmDepthUm + (pose.p_VN_um.z() - pose.ilm_depth_at_tip_um) / 1.38 +
                          (pose.ilm_depth_at_tip_um - testing::kIlmDepthUm))
              .epsilon(1e-3));
    CHECK(pose.timing.total_ms >= pose.timing.bscan_network_ms);
  }
}

// A B-scan classifier that also calls the needle's pixels ILM band (as a classical one can where it
// misses the needle's shadow).
class NeedleAsIlmSegmenter final : public Segmenter {
 public:
  SegmentStatus Segment(const cv::Mat& image, SegmentationOutput* output) override {
    const SegmentStatus status = inner_.Segment(image, output);
    if (status.ok) cv::max(output->probability[2], output->probability[1], output->probability[2]);
    return status;
  }
  int class_count() const override { return 4; }
  cv::Size input_size() const override { return inner_.input_size(); }
  std::string description() const override { return "test-needle-as-ilm/bscan"; }

 private:
  testing::IntensityBandSegmenter inner_{cv::Size(256, 256)};
};

TEST_CASE("NeedlePoseEstimator drops the needle's own reflection from the layer profile") {
  NeedlePoseEstimator estimator(
      std::make_unique<testing::ShadowThresholdSegmenter>(0.37f, cv::Size(256, 128)),
      std::make_unique<NeedleAsIlmSegmenter>(), {});
  Volume volume;
  NeedlePose pose;
  RenderSyntheticNeedle({.p_VN_um = {700.0, 600.0, 600.0}, .theta_z_rad = 0.3, .theta_y_rad = 0.25}, &volume);
  estimator.Estimate(volume, nullptr, &pose);
  INFO(PoseCodeName(pose.code), ": ", pose.message);
  REQUIRE(pose.ok());
  CHECK(pose.summary.layer_samples_on_needle > 10);
  // No ILM left near the needle's axis behind the tip; the real ILM beyond the tip is kept.
  const LayerProfile& layers = pose.layers;
  const double s_tip = (pose.p_VN_um.head<2>() - layers.origin_V_um).dot(layers.direction_V);
  const double slope =
      std::tan(pose.theta_y_rad) * (pose.direction_V.head<2>().dot(layers.direction_V) >= 0 ? 1 : -1);
  int kept_beyond_tip = 0;
  for (std::size_t c = 0; c < layers.ilm_depth_um.size(); ++c) {
    const double s = static_cast<double>(c) * layers.column_spacing_um;
    const double z = layers.ilm_depth_um[c];
    if (!std::isfinite(z)) continue;
    const double ahead = (s - s_tip) * (slope >= 0 ? 1.0 : -1.0);
    if (ahead <= 30.0) CHECK(std::abs(z - (pose.p_VN_um.z() + (s - s_tip) * slope)) >= 90.0 - 1e-6);
    if (ahead > 60.0 && std::abs(z - testing::kIlmDepthUm) < 10.0) ++kept_beyond_tip;
  }
  CHECK(kept_beyond_tip > 5);
  REQUIRE(pose.ilm_found_at_tip);
  CHECK(pose.ilm_depth_at_tip_um == doctest::Approx(testing::kIlmDepthUm).epsilon(0.02));
}

TEST_CASE("NeedlePoseEstimator tells the tip by depth when the shaft leaves through the top") {
  // Steep needle: the shaft leaves the volume at z = 0 inside the XY extent, so neither end of the
  // projected line touches the XY edge.
  NeedlePoseEstimator estimator = MakeEstimator();
  Volume volume;
  NeedlePose pose;
  RenderSyntheticNeedle({.p_VN_um = {700.0, 600.0, 600.0}, .theta_z_rad = 0.8, .theta_y_rad = 0.9}, &volume);
  estimator.Estimate(volume, nullptr, &pose);
  INFO(pose.message);
  REQUIRE(pose.ok());
  CHECK(pose.summary.orientation == "depth");
  CheckTipOfRoundNeedle(pose.p_VN_um, Eigen::Vector3d(700.0, 600.0, 600.0), 25.0);
  CHECK(std::abs(pose.theta_y_rad - 0.9) < 2.0 * std::numbers::pi / 180.0);
}

TEST_CASE("NeedlePoseEstimator ignores a bright reflection that spans every A-scan at the top") {
  // A fixed-pattern reflection (as in the first rows of the Laves volumes) that the B-scan "network"
  // labels needle across the whole slice: the needle is the component that agrees with the projection.
  NeedlePoseEstimator estimator = MakeEstimator();
  Volume volume;
  NeedlePose pose;
  const Eigen::Vector3d tip(700.0, 600.0, 600.0);
  RenderSyntheticNeedle({.p_VN_um = tip, .theta_z_rad = 0.3, .theta_y_rad = 0.25}, &volume);
  const VolumeGeometry& g = volume.geometry();
  for (int j = 0; j < g.bscan_count; ++j) {
    for (int i = 0; i < g.ascan_count; ++i) {
      for (int k = 3; k < 9; ++k) volume.u8()[g.ascan_offset(i, j) + static_cast<std::size_t>(k)] = 250;
    }
  }
  estimator.Estimate(volume, nullptr, &pose);
  INFO(PoseCodeName(pose.code), ": ", pose.message);
  REQUIRE(pose.ok());
  CHECK(pose.summary.bscan_components >= 2);
  CheckTipOfRoundNeedle(pose.p_VN_um, tip, 20.0);
  CHECK(std::abs(pose.theta_y_rad - 0.25) < 1.5 * std::numbers::pi / 180.0);
}

TEST_CASE("NeedlePoseEstimator reports needle_not_found for a volume without a needle") {
  NeedlePoseEstimator estimator = MakeEstimator();
  Volume volume;
  NeedlePose pose;
  RenderSyntheticNeedle({.with_needle = false}, &volume);
  estimator.Estimate(volume, nullptr, &pose);
  CHECK(pose.code == PoseCode::kNeedleNotFound);
  CHECK(pose.message.find("projection") != std::string::npos);
}

TEST_CASE("NeedlePoseEstimator reports tip_hidden when the needle crosses the volume edge to edge") {
  NeedlePoseEstimator estimator = MakeEstimator();
  Volume volume;
  NeedlePose pose;
  // Tip beyond the +y edge: the needle spans the volume from y = 0 to y = max.
  RenderSyntheticNeedle({.p_VN_um = {700.0, 1400.0, 600.0}, .theta_z_rad = 0.0, .theta_y_rad = 0.0}, &volume);
  estimator.Estimate(volume, nullptr, &pose);
  CHECK(pose.code == PoseCode::kTipHidden);
}

TEST_CASE("NeedlePoseEstimator tolerates one lost B-scan at the tip and rejects two in a row") {
  NeedlePoseEstimator estimator = MakeEstimator();
  Volume volume;
  NeedlePose pose;
  const Eigen::Vector3d tip(700.0, 610.0, 600.0);  // between B-scans 30 and 31
  RenderSyntheticNeedle({.p_VN_um = tip, .theta_z_rad = 0.3, .theta_y_rad = 0.25}, &volume);
  volume.set_bscan_present(31, false);
  estimator.Estimate(volume, nullptr, &pose);
  INFO(pose.message);
  REQUIRE(pose.ok());
  CheckTipOfRoundNeedle(pose.p_VN_um, tip, 30.0);
  volume.set_bscan_present(30, false);
  estimator.Estimate(volume, nullptr, &pose);
  CHECK(pose.code == PoseCode::kTooManyLostBScans);
  for (int j = 0; j < 40; ++j) volume.set_bscan_present(j, false);
  estimator.Estimate(volume, nullptr, &pose);
  CHECK(pose.code == PoseCode::kTooManyLostBScans);
  CHECK(pose.message.find("40 of 60") != std::string::npos);
}

TEST_CASE("NeedlePoseEstimator passes a network failure on as segmentation_failed") {
  NeedlePoseEstimator estimator(std::make_unique<testing::FailingSegmenter>(2),
                                std::make_unique<testing::IntensityBandSegmenter>(cv::Size(64, 64)));
  Volume volume;
  RenderSyntheticNeedle({}, &volume);
  NeedlePose pose;
  estimator.Estimate(volume, nullptr, &pose);
  CHECK(pose.code == PoseCode::kSegmentationFailed);
  CHECK_THROWS_AS(NeedlePoseEstimator(std::make_unique<testing::FailingSegmenter>(2),
                                      std::make_unique<testing::FailingSegmenter>(2)),
                  std::invalid_argument);
  CHECK_THROWS_AS((NeedlePoseOptions{.top_fraction = 0.0}.Validate()), std::invalid_argument);
}

// Allocation-free stand-ins at input resolution (scale 1), so that only the pipeline is measured.
class LoopThresholdSegmenter final : public Segmenter {
 public:
  explicit LoopThresholdSegmenter(bool bscan) : bscan_(bscan) {}
  SegmentStatus Segment(const cv::Mat& image, SegmentationOutput* output) override {
    output->probability.resize(bscan_ ? 4 : 2);
    for (auto& map : output->probability) map.create(image.rows, image.cols, CV_32F);
    output->scale_x = output->scale_y = 1.0;
    for (int r = 0; r < image.rows; ++r) {
      const float* in = image.ptr<float>(r);
      for (int c = 0; c < image.cols; ++c) {
        const float v = in[c];
        int label = 0;
        if (!bscan_) {
          label = v < 0.37f ? 1 : 0;
        } else if (v >= 0.9f) {
          label = 1;
        } else if (v >= 0.58f && v < 0.68f) {
          label = 2;
        } else if (v >= 0.74f && v < 0.83f) {
          label = 3;
        }
        for (int k = 0; k < static_cast<int>(output->probability.size()); ++k) {
          output->probability[static_cast<std::size_t>(k)].ptr<float>(r)[c] = k == label ? 1.0f : 0.0f;
        }
      }
    }
    return {};
  }
  int class_count() const override { return bscan_ ? 4 : 2; }
  cv::Size input_size() const override { return {0, 0}; }
  std::string description() const override { return "test-loop-threshold"; }

 private:
  bool bscan_;
};

TEST_CASE("NeedlePoseEstimator allocates nothing per volume after warm-up") {
  NeedlePoseEstimator estimator(std::make_unique<LoopThresholdSegmenter>(false),
                                std::make_unique<LoopThresholdSegmenter>(true));
  Volume volume;
  RenderSyntheticNeedle({}, &volume);
  AxialProjection projection;  // as the assembler hands it over
  projection.Compute(volume, 1);
  NeedlePose pose;
  estimator.Estimate(volume, &projection, &pose);  // warm-up
  REQUIRE(pose.ok());
  std::size_t allocations = 0;
  {
    const ioct::testing::AllocationGuard guard;  // tests/allocation_guard.cc, linked into this program
    estimator.Estimate(volume, &projection, &pose);
    allocations = guard.count();
  }
  REQUIRE(pose.ok());
  CHECK(allocations == 0);
}

}  // namespace
}  // namespace ioct::host
