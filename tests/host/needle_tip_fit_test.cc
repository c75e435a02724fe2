#include "ioct/host/needle_tip_fit.h"

#include <doctest/doctest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <span>
#include <stdexcept>

namespace ioct::host {
namespace {

// An independent renderer of a bevelled needle, written for these tests: a cylinder of outer radius r
// around the axis, cut at the front by the bevel plane; the tip is the bevel's point, on the cylinder's
// underside when the roll is 0 (bevel up), as in the simulator's convention. Every A-scan integrates 4 x 4
// vertical rays spread over its own footprint (so a needle edge inside an A-scan gives a partial level, as
// a beam of about one pitch does), each adding a Gaussian axial profile at its first surface (metal) or at
// both walls of its top and bottom (glass: weaker walls, the lower one seen through the lumen).
struct BevelledNeedle {
  Eigen::Vector3d tip_um{1200.0, 1100.0, 800.0};
  double theta_z_rad = 0.4;   // from +Y towards +X
  double theta_y_rad = 0.15;  // pitch, tip deeper
  double radius_um = 55.0;
  double bevel_angle_rad = 0.35;
  double roll_rad = 0.0;
  bool glass = false;
  double level = 220.0;   // peak of the top reflection, sample units
  double noise = 6.0;     // uniform noise amplitude
  int artefact_rows = 0;  // bright rows at the top of every A-scan (fixed-pattern reflection)
  std::uint64_t seed = 1;
  // A retina (optional): a slab from its ILM, tissue_top_um at the tip's x and tilted along x (so that no
  // depth row holds it everywhere), tissue_thickness_um deep: a bright ILM and RPE line (0.8 x level) and
  // speckled layers between them (0.15-0.45 x level). The needle hides everything below its surface.
  double tissue_top_um = std::numeric_limits<double>::quiet_NaN();
  double tissue_slope_x = 0.2;
  double tissue_thickness_um = 250.0;
};

Eigen::Vector3d Axis(double theta_z, double theta_y) {
  return {std::cos(theta_y) * std::sin(theta_z), std::cos(theta_y) * std::cos(theta_z), std::sin(theta_y)};
}

// Entry and exit depth of the vertical ray through (x, y) in the bevelled cylinder; false on a miss.
bool RayInterval(const BevelledNeedle& n, double x, double y, double* enter, double* exit) {
  const Eigen::Vector3d d = Axis(n.theta_z_rad, n.theta_y_rad);
  Eigen::Vector3d up = Eigen::Vector3d(0, 0, -1) - Eigen::Vector3d(0, 0, -1).dot(d) * d;
  up.normalize();
  const Eigen::Vector3d side = d.cross(up);
  const Eigen::Vector3d u = std::cos(n.roll_rad) * up + std::sin(n.roll_rad) * side;
  const Eigen::Vector3d axis_point = n.tip_um + n.radius_um * u;
  const Eigen::Vector3d bevel_normal = std::sin(n.bevel_angle_rad) * d + std::cos(n.bevel_angle_rad) * u;
  // |(p - axis_point) x d|^2 = r^2 for p = (x, y, z): quadratic in z.
  const Eigen::Vector3d q(x - axis_point.x(), y - axis_point.y(), -axis_point.z());
  const Eigen::Vector3d ez(0, 0, 1);
  const Eigen::Vector3d qp = q - q.dot(d) * d, ep = ez - ez.dot(d) * d;
  const double a = ep.squaredNorm(), b = 2.0 * qp.dot(ep), c = qp.squaredNorm() - n.radius_um * n.radius_um;
  const double disc = b * b - 4 * a * c;
  if (disc <= 0 || a < 1e-12) return false;
  double z0 = (-b - std::sqrt(disc)) / (2 * a), z1 = (-b + std::sqrt(disc)) / (2 * a);
  // Solid where bevel_normal . (p - tip) <= 0 (behind the bevel plane), linear in z.
  const double nz = bevel_normal.z();
  const double rest = bevel_normal.x() * (x - n.tip_um.x()) + bevel_normal.y() * (y - n.tip_um.y()) -
                      bevel_normal.z() * n.tip_um.z();
  const double bound = -rest / nz;  // z where the plane is crossed
  if (nz > 0)
    z1 = std::min(z1, bound);
  else
    z0 = std::max(z0, bound);
  // Only the front 3 mm of shaft exist (the rest is outside any test volume anyway).
  if (z1 <= z0) return false;
  *enter = z0;
  *exit = z1;
  return true;
}

void Render(const BevelledNeedle& n, const VolumeGeometry& g, Volume* volume) {
  volume->Reset(g, SampleType::kUint8);
  std::mt19937_64 rng(n.seed);
  std::uniform_real_distribution<double> noise(0.0, n.noise);
  const double psf = std::max(1.5 * g.spacing_z_um, 6.0);  // axial profile's sigma, um
  std::vector<double> a(static_cast<std::size_t>(g.samples_per_ascan));
  auto data = volume->u8();
  for (int j = 0; j < g.bscan_count; ++j) {
    for (int i = 0; i < g.ascan_count; ++i) {
      std::fill(a.begin(), a.end(), 0.0);
      for (int sy = 0; sy < 4; ++sy) {
        for (int sx = 0; sx < 4; ++sx) {
          const double x = (i + (sx + 0.5) / 4.0 - 0.5) * g.spacing_x_um;
          const double y = (j + (sy + 0.5) / 4.0 - 0.5) * g.spacing_y_um;
          double enter, exit;
          if (!RayInterval(n, x, y, &enter, &exit)) continue;
          auto add = [&](double z, double level) {
            const int kc = static_cast<int>(std::lround(z / g.spacing_z_um));
            for (int k = std::max(0, kc - 6); k <= std::min(g.samples_per_ascan - 1, kc + 6); ++k) {
              const double e = (k * g.spacing_z_um - z) / psf;
              a[static_cast<std::size_t>(k)] += level / 16.0 * std::exp(-0.5 * e * e);
            }
          };
          add(enter, n.glass ? 0.45 * n.level : n.level);
          if (n.glass) add(exit, 0.25 * n.level);
        }
      }
      if (std::isfinite(n.tissue_top_um)) {
        const double x = i * g.spacing_x_um, y = j * g.spacing_y_um;
        double enter = std::numeric_limits<double>::infinity(), exit;
        if (!RayInterval(n, x, y, &enter, &exit)) enter = std::numeric_limits<double>::infinity();
        const double ilm = n.tissue_top_um + n.tissue_slope_x * (x - n.tip_um.x());
        const double rpe = ilm + n.tissue_thickness_um;
        std::uniform_real_distribution<double> speckle(0.15, 0.45);
        for (int k = 0; k < g.samples_per_ascan; ++k) {
          const double z = k * g.spacing_z_um;
          if (z >= enter) break;  // the needle's shadow
          const double e_ilm = (z - ilm) / psf, e_rpe = (z - rpe) / psf;
          a[static_cast<std::size_t>(k)] +=
              0.8 * n.level * (std::exp(-0.5 * e_ilm * e_ilm) + std::exp(-0.5 * e_rpe * e_rpe));
          if (z > ilm && z < rpe) a[static_cast<std::size_t>(k)] += speckle(rng) * n.level;
        }
      }
      std::uint8_t* out = data.data() + g.ascan_offset(i, j);
      for (int k = 0; k < g.samples_per_ascan; ++k) {
        double v = a[static_cast<std::size_t>(k)] + noise(rng);
        if (k < n.artefact_rows) v = 240.0;
        out[k] = static_cast<std::uint8_t>(std::clamp(v, 0.0, 255.0));
      }
    }
  }
}

// The simulator-like grid at reduced size (2.5 x 25 um laterally) and the Laves-like grid (47 um).
VolumeGeometry FineGeometry() {
  VolumeGeometry g;
  g.ascan_count = 800;
  g.bscan_count = 90;
  g.samples_per_ascan = 400;
  g.spacing_x_um = 2.5;
  g.spacing_y_um = 25.0;
  g.spacing_z_um = 3.3;
  return g;
}
VolumeGeometry CoarseGeometry() {
  VolumeGeometry g;
  g.ascan_count = 64;
  g.bscan_count = 64;
  g.samples_per_ascan = 512;
  g.spacing_x_um = 3000.0 / 64;
  g.spacing_y_um = 3000.0 / 64;
  g.spacing_z_um = 3000.0 / 512;
  return g;
}

struct Case {
  BevelledNeedle needle;
  VolumeGeometry geometry;
};

// The prior: the true axis, and a tip moved back along it by `behind_um` and off by `offset`.
NeedleTipFit FitCase(const Case& c, double behind_um, const Eigen::Vector3d& offset = Eigen::Vector3d::Zero(),
                     const NeedleTipFitOptions& options = {}) {
  Volume volume;
  Render(c.needle, c.geometry, &volume);
  const Eigen::Vector3d d = Axis(c.needle.theta_z_rad, c.needle.theta_y_rad);
  NeedleTipFitScratch scratch;
  return FitNeedleTip(volume, c.needle.tip_um - behind_um * d + offset, d, options, &scratch);
}

Eigen::Vector3d ErrorAlongLateralDepth(const NeedleTipFit& fit, const BevelledNeedle& n) {
  const Eigen::Vector3d e = fit.p_VN_um - n.tip_um;
  const Eigen::Vector2d u(std::sin(n.theta_z_rad), std::cos(n.theta_z_rad));
  const Eigen::Vector2d w(-u.y(), u.x());
  return {e.head<2>().dot(u), e.head<2>().dot(w), e.z()};
}

TEST_CASE("FitNeedleTip finds a bevelled metal tip to a fraction of the pitch on the simulator's grid") {
  Case c{.needle = {}, .geometry = FineGeometry()};
  for (const double behind : {0.0, 150.0, 600.0}) {
    const NeedleTipFit fit = FitCase(c, behind);
    REQUIRE_MESSAGE(fit.ok(), fit.message);
    const Eigen::Vector3d e = ErrorAlongLateralDepth(fit, c.needle);
    INFO("prior " << behind << " um behind: along " << e.x() << ", lateral " << e.y() << ", depth " << e.z());
    CHECK(std::abs(e.x()) < 8.0);
    CHECK(std::abs(e.y()) < 8.0);
    CHECK(std::abs(e.z()) < 8.0);
    CHECK(std::abs(fit.moved_along_um - behind) < 10.0);
  }
}

TEST_CASE("FitNeedleTip follows sub-pitch shifts of the tip at 47 um lateral pitch") {
  // The tip moved in quarter pitches along X: the estimate moves with it, not in whole A-scans.
  const VolumeGeometry g = CoarseGeometry();
  double previous = 0.0;
  for (int q = 0; q < 4; ++q) {
    Case c{.needle = {.tip_um = {1500.0 + q * g.spacing_x_um / 4.0, 1500.0, 1200.0},
                      .theta_z_rad = std::numbers::pi / 2.0,
                      .theta_y_rad = 0.2,
                      .radius_um = 150.0,
                      .bevel_angle_rad = 0.3},
           .geometry = g};
    const NeedleTipFit fit = FitCase(c, 300.0);
    REQUIRE_MESSAGE(fit.ok(), fit.message);
    const Eigen::Vector3d e = ErrorAlongLateralDepth(fit, c.needle);
    INFO("shift " << q << "/4 pitch: along " << e.x() << ", lateral " << e.y() << ", depth " << e.z());
    CHECK(std::abs(e.x()) < 0.4 * g.spacing_x_um);
    CHECK(std::abs(e.y()) < 0.4 * g.spacing_x_um);
    CHECK(std::abs(e.z()) < 12.0);
    if (q > 0) CHECK(fit.p_VN_um.x() > previous);  // monotonic in the true shift
    previous = fit.p_VN_um.x();
  }
}

TEST_CASE("FitNeedleTip suppresses fixed-pattern rows that every A-scan shows") {
  Case c{.needle = {.tip_um = {1500.0, 1500.0, 560.0},
                    .theta_z_rad = 2.0,
                    .theta_y_rad = 0.1,
                    .radius_um = 150.0,
                    .artefact_rows = 40},
         .geometry = CoarseGeometry()};
  // The depth window (350 um above the axis, which lies one radius above the tip) reaches the artefact
  // (rows 0-39, 0-234 um): without suppression it would be the brightest surface.
  const NeedleTipFit fit = FitCase(c, 400.0);
  REQUIRE_MESSAGE(fit.ok(), fit.message);
  CHECK(fit.suppressed_rows >= 30);
  const Eigen::Vector3d e = ErrorAlongLateralDepth(fit, c.needle);
  INFO("along " << e.x() << ", lateral " << e.y() << ", depth " << e.z());
  CHECK(std::abs(e.x()) < 0.4 * c.geometry.spacing_x_um);
  CHECK(std::abs(e.z()) < 15.0);
}

TEST_CASE("FitNeedleTip follows the bevel's roll laterally") {
  // Rolled by 90 deg the point lies one radius beside the axis, at the axis' depth: the lateral estimate
  // goes with it. The depth is not checked: seen from above, the front sliver is the cylinder's upper
  // half, so the reported depth lies up to a radius above the point (roll is not fitted).
  Case c{.needle = {.roll_rad = std::numbers::pi / 2.0}, .geometry = FineGeometry()};
  const NeedleTipFit fit = FitCase(c, 100.0);
  REQUIRE_MESSAGE(fit.ok(), fit.message);
  const Eigen::Vector3d e = ErrorAlongLateralDepth(fit, c.needle);
  INFO("along " << e.x() << ", lateral " << e.y() << ", depth " << e.z());
  CHECK(std::abs(e.x()) < 25.0);
  CHECK(std::abs(e.y()) < 0.5 * c.needle.radius_um);
}

TEST_CASE("FitNeedleTip measures the needle's elevation from the shaft behind the bevel") {
  // The prior's pitch is 2 deg off: the elevation is measured from the top surface, not taken from it.
  // Rolled bevels and steep and flat needles; the bevel face (302 um long, sloping) is not the shaft.
  for (const double theta_y : {0.02, 0.15, 0.35}) {
    for (const double roll : {0.0, 1.0}) {
      Case c{.needle = {.theta_y_rad = theta_y, .roll_rad = roll}, .geometry = FineGeometry()};
      Volume volume;
      Render(c.needle, c.geometry, &volume);
      const Eigen::Vector3d prior_axis = Axis(c.needle.theta_z_rad, theta_y + 2.0 * std::numbers::pi / 180.0);
      NeedleTipFitScratch scratch;
      const NeedleTipFit fit = FitNeedleTip(volume, c.needle.tip_um - 100.0 * prior_axis, prior_axis,
                                            NeedleTipFitOptions{}, &scratch);
      REQUIRE_MESSAGE(fit.ok(), fit.message);
      REQUIRE(fit.elevation_ok);
      const double error_deg = (std::atan(fit.elevation_slope) - theta_y) * 180.0 / std::numbers::pi;
      const double sigma_deg = fit.elevation_slope_sigma * 180.0 / std::numbers::pi;
      INFO("theta_y " << theta_y << " roll " << roll << ": error " << error_deg << " deg, sigma " << sigma_deg
                      << " deg over " << fit.elevation_ascans << " A-scans");
      CHECK(std::abs(error_deg) < 0.25);
      CHECK(sigma_deg > 0.0);
      CHECK(sigma_deg < 0.25);
    }
  }
}

TEST_CASE("FitNeedleTip measures the elevation at 47 um lateral pitch with the needle's bevel length") {
  const VolumeGeometry g = CoarseGeometry();
  for (const double theta_y : {0.05, 0.2}) {
    Case c{.needle = {.tip_um = {1500.0, 1900.0, 1200.0},
                      .theta_z_rad = 0.3,
                      .theta_y_rad = theta_y,
                      .radius_um = 150.0},
           .geometry = g};
    // This needle's bevel is 2 r / tan(b) = 822 um long: the needle model tells the fit.
    NeedleTipFitOptions options;
    options.bevel_length_um = 2.0 * c.needle.radius_um / std::tan(c.needle.bevel_angle_rad) + 30.0;
    options.elevation_length_um = 600.0;
    options.behind_um = 1200.0;
    const NeedleTipFit fit = FitCase(c, 300.0, Eigen::Vector3d::Zero(), options);
    REQUIRE_MESSAGE(fit.ok(), fit.message);
    REQUIRE(fit.elevation_ok);
    const double error_deg = (std::atan(fit.elevation_slope) - theta_y) * 180.0 / std::numbers::pi;
    INFO("theta_y " << theta_y << ": error " << error_deg << " deg, sigma "
                    << fit.elevation_slope_sigma * 180.0 / std::numbers::pi << " deg");
    CHECK(std::abs(error_deg) < 1.0);
  }
}

TEST_CASE("FitNeedleTip extrapolates the depth down a steep bevel face") {
  // A needle pitched 52 deg (as a 45 deg needle looks in the vitreous's optical depth): its bevel face, on
  // top with the roll 0, descends at 72 deg (slope 3.1) to the tip on the underside. A depth line limited
  // to slope 2 ended 18 / 28 um above the tip (roll 0 / 0.5); now 12 um below / 4 um above. The end along
  // the axis lies 14-17 um beyond the tip on such a steep face, with either limit (the end level is
  // judged in XY), and the depth follows it down the face: 3 um per um.
  Case c{.needle = {}, .geometry = FineGeometry()};
  c.needle.theta_y_rad = 0.9;
  for (const double roll : {0.0, 0.5}) {
    c.needle.roll_rad = roll;
    const NeedleTipFit fit = FitCase(c, 150.0);
    REQUIRE_MESSAGE(fit.ok(), fit.message);
    const Eigen::Vector3d e = ErrorAlongLateralDepth(fit, c.needle);
    INFO("roll " << roll << ": along " << e.x() << ", lateral " << e.y() << ", depth " << e.z());
    CHECK(std::abs(e.x()) < 20.0);
    CHECK(std::abs(e.y()) < 15.0);
    CHECK(std::abs(e.z()) < 15.0);
  }
}

TEST_CASE("FitNeedleTip follows a needle inside the retina under the layers above it") {
  // The tip 80 um under a tilted retina's ILM, the shaft behind it in the vitreous. Over the inserted part
  // the first surface from above is the ILM, which is not dark below: the needle is its brightest
  // reflection further down, with its shadow under it.
  Case c{.needle = {}, .geometry = FineGeometry()};
  c.needle.theta_y_rad = 0.5;
  c.needle.tissue_top_um = c.needle.tip_um.z() - 80.0;
  NeedleTipFitOptions options;
  options.require_shadow = true;  // as the estimator sets it where the slice shows tissue
  const NeedleTipFit fit = FitCase(c, 150.0, Eigen::Vector3d::Zero(), options);
  REQUIRE_MESSAGE(fit.ok(), fit.message);
  const Eigen::Vector3d e = ErrorAlongLateralDepth(fit, c.needle);
  INFO("along " << e.x() << ", lateral " << e.y() << ", depth " << e.z());
  CHECK(std::abs(e.x()) < 10.0);
  CHECK(std::abs(e.y()) < 20.0);  // 14 um: the edge A-scans under tissue are partly needle, partly retina
  CHECK(std::abs(e.z()) < 10.0);
  // Without it the footprint ends where the needle enters the retina: the tip is found ~150 um short.
  options.below_tissue_level = 1.0;
  const NeedleTipFit short_fit = FitCase(c, 150.0, Eigen::Vector3d::Zero(), options);
  if (short_fit.ok()) CHECK((short_fit.p_VN_um - c.needle.tip_um).norm() > 50.0);
}

TEST_CASE("FitNeedleTip measures a glass pipette's weaker double wall") {
  Case c{.needle = {.glass = true}, .geometry = FineGeometry()};
  const NeedleTipFit fit = FitCase(c, 200.0);
  REQUIRE_MESSAGE(fit.ok(), fit.message);
  const Eigen::Vector3d e = ErrorAlongLateralDepth(fit, c.needle);
  INFO("along " << e.x() << ", lateral " << e.y() << ", depth " << e.z());
  CHECK(std::abs(e.x()) < 10.0);
  CHECK(std::abs(e.z()) < 10.0);
}

TEST_CASE("FitNeedleTip reports a tip at the volume's border as tip_at_border") {
  const VolumeGeometry g = CoarseGeometry();
  Case c{.needle = {.tip_um = {(g.ascan_count - 1) * g.spacing_x_um + 20.0, 1500.0, 1200.0},
                    .theta_z_rad = std::numbers::pi / 2.0,
                    .radius_um = 150.0},
         .geometry = g};
  const NeedleTipFit fit = FitCase(c, 800.0);
  CHECK(fit.code == NeedleTipFitCode::kTipAtBorder);
  CHECK(std::string(NeedleTipFitCodeName(fit.code)) == "tip_at_border");
}

TEST_CASE("FitNeedleTip reports no shaft when the prior is off the needle") {
  Case c{.needle = {}, .geometry = FineGeometry()};
  const NeedleTipFit fit = FitCase(c, 100.0, Eigen::Vector3d(0.0, 0.0, 600.0));  // 600 um too deep
  CHECK(fit.code == NeedleTipFitCode::kNoShaft);
  CHECK(!fit.message.empty());
}

// Fully developed speckle without a needle: exponential intensity of mean `mean` (clipped at 255), one
// value per three depth samples (a speckle grain longer than a sample, as the axial resolution makes it).
// Its brightest grains stand many robust sigmas above the median, as a glass pipette's faint wall does.
void RenderSpeckle(const VolumeGeometry& g, double mean, std::uint64_t seed, Volume* volume) {
  volume->Reset(g, SampleType::kUint8);
  std::mt19937_64 rng(seed);
  std::exponential_distribution<double> intensity(1.0 / mean);
  std::span<std::uint8_t> data = volume->u8();
  double grain = 0.0;
  for (std::size_t n = 0; n < data.size(); ++n) {
    if (n % 3 == 0) grain = std::min(intensity(rng), 255.0);
    data[n] = static_cast<std::uint8_t>(grain);
  }
}

TEST_CASE("FitNeedleTip finds no needle in speckle without one") {
  // A footprint grown through speckle fills the corridor with top surfaces at random depths; on the
  // simulator's grid such a fit once came back ok, 468 um off in depth.
  for (const VolumeGeometry& g : {FineGeometry(), CoarseGeometry()}) {
    for (const std::uint64_t seed : {1u, 2u, 3u}) {
      Volume volume;
      RenderSpeckle(g, 12.0, seed, &volume);
      const Eigen::Vector3d d = Axis(0.4, 0.1);
      const Eigen::Vector3d prior(0.5 * g.ascan_count * g.spacing_x_um, 0.5 * g.bscan_count * g.spacing_y_um,
                                  0.5 * g.samples_per_ascan * g.spacing_z_um);
      NeedleTipFitScratch scratch;
      const NeedleTipFit fit = FitNeedleTip(volume, prior, d, {}, &scratch);
      INFO("pitch " << g.spacing_x_um << " um, seed " << seed << ": " << NeedleTipFitCodeName(fit.code)
                    << ", incoherence " << fit.surface_incoherence << ", " << fit.message);
      CHECK(!fit.ok());
    }
  }
}

TEST_CASE("FitNeedleTip judges a needle's top surface coherent") {
  for (const VolumeGeometry& g : {FineGeometry(), CoarseGeometry()}) {
    Case c{.needle = {.radius_um = g.spacing_x_um > 10.0 ? 150.0 : 55.0}, .geometry = g};
    const NeedleTipFit fit = FitCase(c, 200.0);
    INFO("pitch " << g.spacing_x_um << " um: " << fit.message);
    REQUIRE(fit.ok());
    CHECK(fit.surface_incoherence < 0.5 * NeedleTipFitOptions{}.max_surface_incoherence);
  }
}

TEST_CASE("FitNeedleTip's 95 % ellipsoid holds most true tips over random poses and grids") {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  int inside = 0, total = 0;
  for (int n = 0; n < 24; ++n) {
    const bool coarse = n % 2 == 1;
    const VolumeGeometry g = coarse ? CoarseGeometry() : FineGeometry();
    Case c{.needle = {.tip_um = {g.ascan_count * g.spacing_x_um * (0.45 + 0.1 * uniform(rng)),
                                 g.bscan_count * g.spacing_y_um * (0.45 + 0.1 * uniform(rng)),
                                 600.0 + 300.0 * uniform(rng)},
                      .theta_z_rad = 6.28 * uniform(rng),
                      .theta_y_rad = 0.3 * uniform(rng),
                      .radius_um = coarse ? 150.0 : 55.0,
                      .roll_rad = 0.6 * (uniform(rng) - 0.5),
                      .seed = static_cast<std::uint64_t>(n + 10)},
           .geometry = g};
    const NeedleTipFit fit = FitCase(c, 200.0 * uniform(rng));
    REQUIRE_MESSAGE(fit.ok(), fit.message);
    const Eigen::Matrix3d& S = fit.covariance_um2;
    CHECK((S - S.transpose()).norm() < 1e-9);
    CHECK(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(S).eigenvalues().minCoeff() > 0.0);
    const Eigen::Vector3d e = fit.p_VN_um - c.needle.tip_um;
    inside += e.dot(S.ldlt().solve(e)) <= kChiSquare95ThreeDof ? 1 : 0;
    ++total;
  }
  INFO(inside << " of " << total << " inside the 95 % ellipsoid");
  CHECK(inside >= 0.8 * total);
}

TEST_CASE("NeedleTipFitOptions::Validate names the field and the range") {
  NeedleTipFitOptions options;
  options.end_level = 1.5;
  CHECK_THROWS_WITH_AS(options.Validate(), doctest::Contains("end_level"), std::invalid_argument);
  options = {};
  options.model_sigma_um = -1.0;
  CHECK_THROWS_WITH_AS(options.Validate(), doctest::Contains("model_sigma_um"), std::invalid_argument);
  options = {};
  options.max_surface_incoherence = 0.0;
  CHECK_THROWS_WITH_AS(options.Validate(), doctest::Contains("max_surface_incoherence"),
                       std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host
