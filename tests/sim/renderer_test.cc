#include "ioct/sim/renderer.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "ioct/host/axial_projection.h"
#include "sim_test_scenes.h"

namespace ioct::sim {
namespace {

using testing::FlatTissueScene;

// Mean of samples [k0, k1) of A-scan (i, j).
double MeanSamples(const host::Volume& volume, int i, int j, int k0, int k1) {
  double sum = 0.0;
  for (int k = k0; k < k1; ++k) sum += volume.At(i, j, k);
  return sum / (k1 - k0);
}

// Depth profile of B-scan j averaged over A-scans [i0, i1).
std::vector<double> MeanProfile(const host::Volume& volume, int j, int i0, int i1) {
  const int samples = volume.geometry().samples_per_ascan;
  std::vector<double> profile(static_cast<std::size_t>(samples), 0.0);
  for (int i = i0; i < i1; ++i) {
    for (int k = 0; k < samples; ++k) profile[k] += volume.At(i, j, k) / (i1 - i0);
  }
  return profile;
}

// Sample where the smoothed profile rises (sign +1) or falls (-1) most steeply within [k0, k1).
int SteepestEdge(const std::vector<double>& profile, int k0, int k1, int sign) {
  int best = k0;
  double best_slope = -1e30;
  for (int k = k0; k < k1; ++k) {
    const double slope = sign * ((profile[k + 1] + profile[k + 2]) - (profile[k - 1] + profile[k - 2])) / 2.0;
    if (slope > best_slope) {
      best_slope = slope;
      best = k;
    }
  }
  return best;
}

}  // namespace

TEST_CASE("A metal needle's shadow removes the retina's signal below it down to the noise floor") {
  const SceneParameters scene = FlatTissueScene();
  host::Volume volume;
  GroundTruth truth;
  RenderVolume(scene, &volume, &truth);
  const int j = 5;  // behind the tip: the shaft crosses this B-scan at x = 1250 um (i = 100)
  REQUIRE(truth.NeedleAt(100, j));
  REQUIRE_FALSE(truth.NeedleAt(50, j));
  const int ilm = static_cast<int>(truth.At(truth.ilm_k, 100, j));
  const int bruch = static_cast<int>(truth.At(truth.bruch_k, 100, j));
  const int below_needle = static_cast<int>(truth.At(truth.needle_bottom_k, 100, j)) + 8;
  REQUIRE(below_needle < ilm);
  double shadow = 0.0, lit = 0.0, noise = 0.0;
  for (int i = 99; i <= 101; ++i) shadow += MeanSamples(volume, i, j, ilm, bruch) / 3.0;
  for (int i = 49; i <= 51; ++i) lit += MeanSamples(volume, i, j, ilm, bruch) / 3.0;
  for (int i = 49; i <= 51; ++i) noise += MeanSamples(volume, i, j, 5, 60) / 3.0;  // air above the vitreous
  CHECK(lit > noise + 50.0);
  CHECK(std::abs(shadow - noise) < 4.0);
  CHECK(MeanSamples(volume, 100, j, below_needle, 1024) < noise + 4.0);
  // The top surface reflection saturates (speckle still dims some of its samples).
  const int top = static_cast<int>(std::lround(truth.At(truth.needle_top_k, 100, j)));
  double brightest = 0.0;
  for (int i = 99; i <= 101; ++i) {
    for (int k = top - 2; k <= top + 3; ++k) brightest = std::max(brightest, volume.At(i, j, k));
  }
  CHECK(brightest >= 250.0);
}

TEST_CASE("Refraction stretches depths below the first interface by the refractive index") {
  SceneParameters scene = FlatTissueScene();
  scene.needle.present = false;
  host::Volume volume;
  GroundTruth with_n, without_n;
  RenderVolume(scene, &volume, &with_n);
  const std::vector<double> profile_n = MeanProfile(volume, 10, 0, 200);
  scene.refractive_index = 1.0;
  RenderVolume(scene, &volume, &without_n);
  const std::vector<double> profile_1 = MeanProfile(volume, 10, 0, 200);
  const double surface_k = with_n.At(with_n.vitreous_surface_k, 100, 10);
  CHECK(surface_k == doctest::Approx(300.0 / 3.3));
  // Truth: optical distance from the vitreous surface to Bruch's membrane scales by n.
  const double depth_n = with_n.At(with_n.bruch_k, 100, 10) - surface_k;
  const double depth_1 = without_n.At(without_n.bruch_k, 100, 10) - surface_k;
  CHECK(depth_n / depth_1 == doctest::Approx(1.38).epsilon(1e-6));
  // Image: the RPE's lower edge sits where truth says in both renders, so the image scales by n too.
  const int edge_n = SteepestEdge(profile_n, static_cast<int>(with_n.At(with_n.bruch_k, 100, 10)) - 15,
                                  static_cast<int>(with_n.At(with_n.bruch_k, 100, 10)) + 15, -1);
  const int edge_1 = SteepestEdge(profile_1, static_cast<int>(without_n.At(without_n.bruch_k, 100, 10)) - 15,
                                  static_cast<int>(without_n.At(without_n.bruch_k, 100, 10)) + 15, -1);
  CHECK((edge_n - surface_k) / (edge_1 - surface_k) == doctest::Approx(1.38).epsilon(0.02));
}

TEST_CASE("ILM and RPE in the truth maps sit on the intensity edges of the volume") {
  SceneParameters scene = FlatTissueScene();
  scene.needle.present = false;
  host::Volume volume;
  GroundTruth truth;
  RenderVolume(scene, &volume, &truth);
  for (int j : {3, 10, 17}) {
    const std::vector<double> profile = MeanProfile(volume, j, 0, 200);
    const double ilm = truth.At(truth.ilm_k, 100, j);
    const double bruch = truth.At(truth.bruch_k, 100, j);
    const double rpe_top = truth.At(truth.rpe_top_k, 100, j);
    CHECK(std::abs(SteepestEdge(profile, static_cast<int>(ilm) - 12, static_cast<int>(ilm) + 12, +1) - ilm) <=
          2.0);
    CHECK(std::abs(SteepestEdge(profile, static_cast<int>(bruch) - 12, static_cast<int>(bruch) + 12, -1) -
                   bruch) <= 2.5);
    // The RPE is the brightest band of the retina.
    const auto brightest = std::max_element(profile.begin() + static_cast<long>(ilm) + 3,
                                            profile.begin() + static_cast<long>(bruch));
    const double brightest_k = static_cast<double>(brightest - profile.begin());
    CHECK(brightest_k >= rpe_top - 2.0);
    CHECK(brightest_k <= bruch + 1.0);
  }
}

TEST_CASE("Lost B-scans are the ones truth lists, zeroed or repeated") {
  SceneParameters scene = FlatTissueScene();
  scene.imaging.lost_bscan_fraction = 0.25;
  host::Volume volume;
  GroundTruth truth;
  RenderVolume(scene, &volume, &truth);
  REQUIRE(truth.lost_bscans.size() == 5);
  CHECK(volume.LostBScans() == truth.lost_bscans);
  const std::size_t bscan_bytes = 200 * 1024;
  auto frame = [&](int j) {
    return volume.bytes().subspan(static_cast<std::size_t>(j) * bscan_bytes, bscan_bytes);
  };
  for (int j = 0; j < 20; ++j) {
    const bool lost =
        std::find(truth.lost_bscans.begin(), truth.lost_bscans.end(), j) != truth.lost_bscans.end();
    const auto bytes = frame(j);
    const bool all_zero = std::all_of(bytes.begin(), bytes.end(), [](std::uint8_t v) { return v == 0; });
    CHECK(all_zero == lost);
  }
  scene.imaging.lost_bscan_fill = LostBScanFill::kRepeat;
  RenderVolume(scene, &volume, &truth);
  for (int j : truth.lost_bscans) {
    if (j == 0) continue;
    CHECK(std::equal(frame(j).begin(), frame(j).end(), frame(j - 1).begin()));
    CHECK_FALSE(volume.bscan_present(j));
  }
  CHECK(ChooseLostBScans(3, 100, 0.1).size() == 10);
  CHECK(ChooseLostBScans(3, 100, 0.1) == ChooseLostBScans(3, 100, 0.1));
}

TEST_CASE("The axial projection shows the needle footprint where truth puts it") {
  for (SceneKind kind : {SceneKind::kTissue, SceneKind::kAir}) {
    SceneParameters scene = FlatTissueScene();
    scene.kind = kind;
    scene.needle.theta_z_rad = 0.5;
    scene.needle.theta_y_rad = 0.2;
    scene.needle.p_VN_um = {1400.0, 1600.0, 1000.0};
    if (kind == SceneKind::kAir) {
      scene.vitreous.present = false;
      scene.retina.present = false;  // needle in air, no tissue: its reflection shows, not a shadow
    }
    host::Volume volume;
    GroundTruth truth;
    RenderVolume(scene, &volume, &truth);
    host::AxialProjection projection;
    projection.Compute(volume, 2);
    double inside = 0.0, outside = 0.0, outside_square = 0.0;
    int inside_count = 0, outside_count = 0;
    for (int j = 0; j < 20; ++j) {
      for (int i = 0; i < 200; ++i) {
        const double value = projection.image().at<float>(j, i);
        if (truth.NeedleAt(i, j)) {
          inside += value;
          ++inside_count;
        } else {
          outside += value;
          outside_square += value * value;
          ++outside_count;
        }
      }
      // Each row the needle crosses has its extreme projection value inside the footprint.
      int extreme = -1;
      double extreme_value = 0.0;
      bool crosses = false;
      for (int i = 0; i < 200; ++i) {
        const double value = projection.image().at<float>(j, i) * (kind == SceneKind::kTissue ? -1.0 : 1.0);
        crosses = crosses || truth.NeedleAt(i, j);
        if (extreme < 0 || value > extreme_value) {
          extreme = i;
          extreme_value = value;
        }
      }
      if (crosses && kind == SceneKind::kTissue) {
        bool near_footprint = false;
        for (int i = std::max(0, extreme - 2); i <= std::min(199, extreme + 2); ++i)
          near_footprint |= truth.NeedleAt(i, j);
        CHECK_MESSAGE(near_footprint, "row " << j << " extreme at column " << extreme);
      }
    }
    REQUIRE(inside_count > 20);
    inside /= inside_count;
    outside /= outside_count;
    const double outside_sigma = std::sqrt(outside_square / outside_count - outside * outside);
    if (kind == SceneKind::kTissue) {
      CHECK(inside < outside - 5.0);
    } else {
      // In air with no tissue only the needle's reflection adds to the noise floor's mean.
      CHECK(inside > outside + 2.0 * outside_sigma);
    }
  }
}

TEST_CASE("RenderVolume gives identical volumes for any thread count") {
  const SceneParameters scene = RandomScene(SceneKind::kTissue, 21, testing::SmallGeometry());
  host::Volume one, two, three;
  RenderOptions options;
  options.threads = 1;
  RenderVolume(scene, &one, nullptr, options);
  options.threads = 2;
  RenderVolume(scene, &two, nullptr, options);
  options.threads = 3;
  RenderVolume(scene, &three, nullptr, options);
  CHECK(std::equal(one.bytes().begin(), one.bytes().end(), two.bytes().begin()));
  CHECK(std::equal(one.bytes().begin(), one.bytes().end(), three.bytes().begin()));
  SceneParameters other = scene;
  other.seed = 22;
  RenderVolume(other, &two, nullptr, options);
  CHECK_FALSE(std::equal(one.bytes().begin(), one.bytes().end(), two.bytes().begin()));
}

TEST_CASE("The tip truth is the needle pose in voxels with its optical depth below the vitreous surface") {
  SceneParameters scene = FlatTissueScene();
  scene.needle.p_VN_um = {1111.0, 1333.0, 1300.0};  // inside the retina
  scene.needle.punctured = true;
  scene.needle.theta_y_rad = 0.3;
  host::Volume volume;
  GroundTruth truth;
  RenderVolume(scene, &volume, &truth);
  CHECK(truth.contact_state == "inserted");
  CHECK(truth.tip_voxel.i == doctest::Approx(1111.0 / 12.5));
  CHECK(truth.tip_voxel.j == doctest::Approx(1333.0 / 125.0));
  CHECK(truth.tip_optical_depth_um == doctest::Approx(300.0 + 1.38 * (1300.0 - 300.0)));
  CHECK(truth.tip_voxel.k == doctest::Approx(truth.tip_optical_depth_um / 3.3));
  CHECK(truth.theta_y_optical_rad == doctest::Approx(std::atan(1.38 * std::tan(0.3))));
}

TEST_CASE("A touching needle indents the retina under its tip and leaves it flat far away") {
  SceneParameters scene = FlatTissueScene();
  scene.needle.theta_y_rad = 0.4;
  host::Volume volume;
  GroundTruth flat;
  scene.needle.present = false;
  RenderVolume(scene, &volume, &flat);
  const double ilm_um = flat.At(flat.ilm_k, 100, 12) * 3.3;
  const double ilm_geometric_um = 300.0 + (ilm_um - 300.0) / 1.38;
  scene.needle.present = true;
  scene.needle.p_VN_um = {1250.0, 1500.0, ilm_geometric_um + 30.0};
  GroundTruth touched;
  RenderVolume(scene, &volume, &touched);
  CHECK(touched.contact_state == "touching");
  CHECK(touched.indentation_depth_um == doctest::Approx(31.0).epsilon(0.05));
  CHECK(touched.At(touched.ilm_k, 100, 12) - flat.At(flat.ilm_k, 100, 12) > 20.0 * 1.38 / 3.3);
  CHECK(touched.At(touched.ilm_k, 10, 2) == doctest::Approx(flat.At(flat.ilm_k, 10, 2)).epsilon(1e-4));
}

TEST_CASE("Gamma speckle with more looks is smoother than Rayleigh speckle") {
  SceneParameters scene = FlatTissueScene();
  scene.needle.present = false;
  auto spread = [&](SpeckleModel model) {
    scene.imaging.speckle_model = model;
    scene.imaging.speckle_looks = 4;
    host::Volume volume;
    GroundTruth truth;
    RenderVolume(scene, &volume, &truth);
    const int k0 = static_cast<int>(truth.At(truth.ilm_k, 100, 10)) + 14;  // inside the ganglion cell layer
    double sum = 0.0, square = 0.0;
    int count = 0;
    for (int i = 0; i < 200; ++i) {
      for (int k = k0; k < k0 + 5; ++k) {
        const double v = volume.At(i, 10, k);
        sum += v;
        square += v * v;
        ++count;
      }
    }
    return std::sqrt(square / count - (sum / count) * (sum / count));
  };
  CHECK(spread(SpeckleModel::kGamma) < 0.8 * spread(SpeckleModel::kRayleigh));
}

TEST_CASE("RenderVolume writes uint16 volumes, the mirror artefact and axial motion on request") {
  SceneParameters scene = FlatTissueScene();
  scene.needle.present = false;
  scene.imaging.sample_type = host::SampleType::kUint16;
  host::Volume volume;
  GroundTruth truth;
  RenderVolume(scene, &volume, &truth);
  CHECK(volume.sample_type() == host::SampleType::kUint16);
  CHECK(*std::max_element(volume.u16().begin(), volume.u16().end()) > 50000);

  scene.imaging.sample_type = host::SampleType::kUint8;
  scene.imaging.zero_delay_depth_um = 500.0;  // the vitreous surface (300 um) folds to 700 um
  RenderVolume(scene, &volume, &truth);
  const int folded = static_cast<int>(std::lround(700.0 / 3.3));
  auto band = [&] {
    double sum = 0.0;
    for (int i = 0; i < 200; ++i) sum += MeanSamples(volume, i, 10, folded - 1, folded + 2) / 200.0;
    return sum;
  };
  const double without = band();
  scene.imaging.mirror_artifact = true;
  scene.imaging.mirror_gain_db = -3.0;
  RenderVolume(scene, &volume, &truth);
  CHECK(band() > without + 20.0);

  scene.imaging.mirror_artifact = false;
  scene.imaging.axial_motion_um = 5.0;
  RenderVolume(scene, &volume, &truth);
  REQUIRE(truth.axial_offset_um.size() == 20);
  CHECK(truth.axial_offset_um[0] == 0.0);
  const double shift_um = truth.axial_offset_um[15];
  CHECK(std::abs(shift_um) > 0.1);
  CHECK(truth.At(truth.bruch_k, 100, 15) - truth.At(truth.bruch_k, 100, 0) ==
        doctest::Approx(shift_um / 3.3).epsilon(1e-3));  // the vitreous surface moves too: no stretch
}

}  // namespace ioct::sim
