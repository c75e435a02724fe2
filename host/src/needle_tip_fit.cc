// Stage 5b of the pose pipeline (docs/vision.md, issue 11): the tip in 3-D from the raw intensities around
// the networks' prior. The steps are described in needle_tip_fit.h.
#include "ioct/host/needle_tip_fit.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "ioct/host/virtual_bscan.h"

namespace ioct::host {
namespace {

constexpr float kNoSurface = std::numeric_limits<float>::quiet_NaN();
// Fewest pairs of neighbouring footprint A-scans along a grid axis for the surface's coherence to be
// judged; a footprint with fewer along both axes is no needle's surface (kNoShaft).
constexpr std::size_t kMinSurfacePairs = 8;
// Steepest slope (optical depth per horizontal um) of the top surface near the end that the depth line
// accepts: a bevel face descends at the needle's pitch plus the bevel angle, and the vitreous's optical
// depth steepens it further (a 46 deg needle under n = 1.34 shows at 54 deg, its 20 deg bevel face at
// ~72 deg: slope 3.0; 3.6 was measured on a simulated volume). It was 2 (63 deg), which cut the
// extrapolation to the tip short by 30-100 um in depth on steep needles in tissue scenes. 6 = 80.5 deg.
constexpr double kMaxFrontSlope = 6.0;

NeedleTipFit Failed(NeedleTipFit fit, NeedleTipFitCode code, std::string message) {
  fit.code = code;
  fit.message = std::move(message);
  return fit;
}

// Sample (i, j, k) of either sample type, without checks (callers stay in range).
inline float Sample(const Volume& volume, std::size_t offset) {
  return volume.sample_type() == SampleType::kUint8 ? static_cast<float>(volume.u8()[offset])
                                                    : static_cast<float>(volume.u16()[offset]);
}

// Distance between successive grid lines crossed along the XY unit direction `u` (um): the grid's
// quantisation of a position measured along u.
double PitchAlong(const VolumeGeometry& g, const Eigen::Vector2d& u) {
  const double a = u.x() / g.spacing_x_um, b = u.y() / g.spacing_y_um;
  return 1.0 / std::max(std::sqrt(a * a + b * b), 1e-12);
}

// A sample above the per-depth background.
inline double Suppressed(const Volume& volume, const std::vector<double>& background, std::size_t offset,
                         int k) {
  return static_cast<double>(Sample(volume, offset + static_cast<std::size_t>(k))) -
         background[static_cast<std::size_t>(k)];
}

// The peak of a reflection at least two samples deep in the suppressed samples [k_lo, k_hi]: each sample's
// level is the smaller of itself and its brighter depth neighbour, so that isolated single-sample noise
// (salt) is not a surface. 0 for an empty range.
float PeakLevel(const Volume& volume, const std::vector<double>& background, std::size_t offset, int k_lo,
                int k_hi) {
  if (k_lo > k_hi) return 0.0f;
  float peak = 0.0f, previous = 0.0f;
  float current = static_cast<float>(Suppressed(volume, background, offset, k_lo));
  for (int k = k_lo; k <= k_hi; ++k) {
    const float next = k < k_hi ? static_cast<float>(Suppressed(volume, background, offset, k + 1)) : 0.0f;
    peak = std::max(peak, std::min(current, std::max(previous, next)));
    previous = current;
    current = next;
  }
  return peak;
}

// The first reflection from above in samples [k_lo, k_hi] of the A-scan at `offset`: the first local
// maximum of the suppressed samples after they reach `half` (half the A-scan's peak), refined by a parabola
// through it and its neighbours (the axial profile is centred on the interface); a plateau (saturated, or
// a solid that reflects throughout) gives its upper edge. Optical depth, um; NaN when nothing reaches
// `half`.
double TopSurfaceUm(const Volume& volume, const std::vector<double>& background, std::size_t offset, int k_lo,
                    int k_hi, float half, double dz) {
  auto value = [&](int k) { return Suppressed(volume, background, offset, k); };
  int k = k_lo;
  while (k <= k_hi && value(k) < half) ++k;
  if (k > k_hi) return std::numeric_limits<double>::quiet_NaN();
  while (k < k_hi && value(k + 1) > value(k)) ++k;
  // A plateau (saturated, or a solid that reflects throughout): its upper edge, where the samples cross
  // half the plateau's level on the way up.
  if (k < k_hi && value(k + 1) == value(k)) {
    int first = k;
    while (first > k_lo && value(first - 1) == value(k)) --first;
    if (first == k_lo) return first * dz;
    const double below = value(first - 1), level = value(k);
    const double fraction =
        level > below ? std::clamp((0.5 * level - below) / (level - below), 0.0, 1.0) : 1.0;
    return (first - 1 + fraction) * dz;
  }
  if (k == k_lo || k == k_hi) return k * dz;
  const double a = value(k - 1), b = value(k), c = value(k + 1);
  const double curvature = a - 2.0 * b + c;
  const double shift = curvature < 0.0 ? std::clamp(0.5 * (a - c) / curvature, -0.5, 0.5) : 0.0;
  return (k + shift) * dz;
}

// A metal needle hides what lies below its reflection; tissue goes on reflecting. Whether the A-scan at
// `offset` is dark below its surface at `top_um`: raw samples against the raw level at the surface (the
// background suppression would also remove a flat retina's own contrast); the window starts where the
// surface's bright run (>= half its level) ends, and the run itself is at most max_reflection_um deep.
bool Shadowed(const Volume& volume, std::size_t offset, double top_um, double dz,
              const NeedleTipFitOptions& options) {
  const int K = volume.geometry().samples_per_ascan;
  const int k_top = std::clamp(static_cast<int>(std::ceil(top_um / dz)), 0, K - 1);
  const double surface = Sample(volume, offset + static_cast<std::size_t>(k_top));
  int k_end = k_top;
  while (k_end + 1 < K && Sample(volume, offset + static_cast<std::size_t>(k_end) + 1) >= 0.5 * surface)
    ++k_end;
  const int s0 = std::min(K - 1, k_end + 2);
  const int s1 = std::min(K - 1, k_end + 2 + static_cast<int>(std::floor(options.shadow_depth_um / dz)));
  double sum = 0.0;
  for (int k = s0; k <= s1; ++k) sum += Sample(volume, offset + static_cast<std::size_t>(k));
  return (k_end - k_top) * dz <= options.max_reflection_um &&
         !(s1 >= s0 && sum / (s1 - s0 + 1) > options.shadow_fraction * surface);
}

double Median(std::vector<float>* values) {
  if (values->empty()) return 0.0;
  auto middle = values->begin() + static_cast<std::ptrdiff_t>(values->size() / 2);
  std::nth_element(values->begin(), middle, values->end());
  return *middle;
}

// Binary dilation of `mask` (CV_8U) by a (2 radius_u + 1) x (2 radius_v + 1) rectangle into `out`, by two
// running-count passes; no allocation once `temp` and `out` have the mask's size.
void DilateRectangle(const cv::Mat& mask, int radius_u, int radius_v, cv::Mat* temp, cv::Mat* out) {
  temp->create(mask.size(), CV_8U);
  out->create(mask.size(), CV_8U);
  for (int v = 0; v < mask.rows; ++v) {
    const std::uint8_t* in = mask.ptr<std::uint8_t>(v);
    std::uint8_t* row = temp->ptr<std::uint8_t>(v);
    int count = 0;  // nonzero pixels in [u - radius_u, u + radius_u]
    for (int u = 0; u < std::min(radius_u, mask.cols); ++u) count += in[u] != 0;
    for (int u = 0; u < mask.cols; ++u) {
      if (u + radius_u < mask.cols) count += in[u + radius_u] != 0;
      if (u - radius_u - 1 >= 0) count -= in[u - radius_u - 1] != 0;
      row[u] = count > 0 ? 255 : 0;
    }
  }
  for (int u = 0; u < mask.cols; ++u) {
    int count = 0;
    for (int v = 0; v < std::min(radius_v, mask.rows); ++v) count += temp->at<std::uint8_t>(v, u) != 0;
    for (int v = 0; v < mask.rows; ++v) {
      if (v + radius_v < mask.rows) count += temp->at<std::uint8_t>(v + radius_v, u) != 0;
      if (v - radius_v - 1 >= 0) count -= temp->at<std::uint8_t>(v - radius_v - 1, u) != 0;
      out->at<std::uint8_t>(v, u) = count > 0 ? 255 : 0;
    }
  }
}

// Step 4b: the elevation from the top surface of the region's A-scans on the shaft behind the bevel,
// z = a + slope t + c l + e l^2 by IRLS (Huber at 1.5 robust sigmas), t and l relative to the end. Sets
// fit->elevation_* (elevation_ok stays false with too few A-scans or too short a section).
template <typename Along, typename Across>
void FitElevation(const VolumeGeometry& g, int i0, int j0, int i1, int j1, const std::vector<int>& region,
                  const std::vector<float>& top, const Along& along, const Across& across, double t_end,
                  double l_tip, double lateral_half_width, const NeedleTipFitOptions& options,
                  std::vector<Eigen::Vector3d>* points, std::vector<float>* residuals, NeedleTipFit* fit) {
  const int ni = i1 - i0 + 1;
  const double t_far = -options.bevel_length_um - options.elevation_length_um;
  const double t_near = -options.bevel_length_um;
  points->clear();
  double t_min = std::numeric_limits<double>::infinity(), t_max = -t_min, l_min = t_min, l_max = -t_min;
  for (int j = j0; j <= j1; ++j) {
    for (int i = i0; i <= i1; ++i) {
      const std::size_t c = static_cast<std::size_t>(j - j0) * ni + (i - i0);
      if (!region[c] || std::isnan(top[c])) continue;
      const double t = along(i, j) - t_end, l = across(i, j) - l_tip;
      if (t < t_far || t > t_near || std::abs(l) > lateral_half_width) continue;
      points->emplace_back(t, l, top[c]);
      t_min = std::min(t_min, t), t_max = std::max(t_max, t);
      l_min = std::min(l_min, l), l_max = std::max(l_max, l);
    }
  }
  fit->elevation_ascans = static_cast<int>(points->size());
  const double pitch = std::max(g.spacing_x_um, g.spacing_y_um);
  if (points->size() < 8 || t_max - t_min < std::max(3.0 * pitch, 0.25 * options.elevation_length_um)) return;
  const double t_mid = 0.5 * (t_min + t_max);  // centred along t for conditioning
  // The cross-section's curvature needs A-scans at three lateral positions at least; else the plane only.
  const bool curvature = l_max - l_min >= 2.0 * std::min(g.spacing_x_um, g.spacing_y_um);
  auto regressors = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector4d(1.0, p.x() - t_mid, p.y(), p.y() * p.y());
  };
  Eigen::Vector4d beta = Eigen::Vector4d::Zero();
  Eigen::Matrix4d normal = Eigen::Matrix4d::Zero();
  double scale = std::numeric_limits<double>::infinity();
  for (int iteration = 0; iteration < 5; ++iteration) {
    normal.setZero();
    Eigen::Vector4d rhs = Eigen::Vector4d::Zero();
    for (const Eigen::Vector3d& p : *points) {
      const Eigen::Vector4d x = regressors(p);
      const double r = std::abs(p.z() - x.dot(beta));
      const double weight = iteration == 0 || r <= scale ? 1.0 : scale / r;
      normal += weight * x * x.transpose();
      rhs += weight * p.z() * x;
    }
    if (!curvature) normal.row(3).setZero(), normal.col(3).setZero(), normal(3, 3) = 1.0, rhs[3] = 0.0;
    const Eigen::LDLT<Eigen::Matrix4d> ldlt(normal);
    const Eigen::Vector4d next = ldlt.solve(rhs);
    if (ldlt.info() != Eigen::Success || !next.allFinite()) return;
    beta = next;
    residuals->clear();
    for (const Eigen::Vector3d& p : *points)
      residuals->push_back(static_cast<float>(std::abs(p.z() - regressors(p).dot(beta))));
    scale = std::max(1.5 * 1.4826 * Median(residuals), 0.5 * g.spacing_z_um);
  }
  // Covariance of the coefficients: the inliers' residual variance times (X^T W X)^-1.
  double inlier_sum2 = 0.0, inliers = 0.0;
  for (const Eigen::Vector3d& p : *points) {
    const double r = p.z() - regressors(p).dot(beta);
    if (std::abs(r) > scale) continue;
    inlier_sum2 += r * r, inliers += 1.0;
  }
  const double variance =
      std::max(inlier_sum2 / std::max(inliers - 4.0, 1.0), g.spacing_z_um * g.spacing_z_um / 12.0);
  const Eigen::Matrix4d covariance = variance * normal.inverse();
  if (!covariance.allFinite() || !(covariance(1, 1) > 0.0)) return;
  fit->elevation_slope = beta[1];
  fit->elevation_slope_sigma = std::sqrt(covariance(1, 1));
  fit->elevation_ok = true;
}

}  // namespace

void NeedleFootprintGate::Build(const cv::Mat& probability_map, double map_scale_x, double map_scale_y,
                                const VolumeGeometry& g, double probability, double margin_um) {
  cv::compare(probability_map, probability, mask_, cv::CMP_GE);
  const int radius_u = std::max(
      1, static_cast<int>(std::ceil(std::max(margin_um, g.spacing_x_um) / (map_scale_x * g.spacing_x_um))));
  const int radius_v = std::max(
      1, static_cast<int>(std::ceil(std::max(margin_um, g.spacing_y_um) / (map_scale_y * g.spacing_y_um))));
  DilateRectangle(mask_, radius_u, radius_v, &temp_, &allowed);
  scale_x = map_scale_x;
  scale_y = map_scale_y;
}

void NeedleTipFitOptions::Validate() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("NeedleTipFitOptions::Validate: " + what);
  };
  auto positive = [&](double value, const char* name) {
    if (!std::isfinite(value) || value <= 0.0)
      fail(std::string(name) + " = " + std::to_string(value) + "; expected a finite value > 0");
  };
  auto fraction = [&](double value, const char* name) {
    if (!(value > 0.0 && value < 1.0))
      fail(std::string(name) + " = " + std::to_string(value) + "; expected (0, 1)");
  };
  fraction(background_quantile, "background_quantile");
  fraction(footprint_level, "footprint_level");
  fraction(end_level, "end_level");
  positive(corridor_half_width_um, "corridor_half_width_um");
  positive(behind_um, "behind_um");
  positive(reference_length_um, "reference_length_um");
  positive(depth_above_um, "depth_above_um");
  positive(depth_below_um, "depth_below_um");
  positive(front_length_um, "front_length_um");
  positive(bridge_gap_um, "bridge_gap_um");
  positive(track_depth_um, "track_depth_um");
  positive(max_surface_slope, "max_surface_slope");
  positive(shadow_depth_um, "shadow_depth_um");
  positive(max_reflection_um, "max_reflection_um");
  fraction(shadow_fraction, "shadow_fraction");
  if (!(below_tissue_level >= 0.0 && below_tissue_level <= 1.0))
    fail("below_tissue_level = " + std::to_string(below_tissue_level) + "; expected [0, 1] (1: never)");
  positive(min_contrast_sigma, "min_contrast_sigma");
  positive(covariance_scale, "covariance_scale");
  positive(max_surface_incoherence, "max_surface_incoherence");
  positive(bevel_length_um, "bevel_length_um");
  positive(elevation_length_um, "elevation_length_um");
  if (!std::isfinite(border_pitches) || border_pitches < 0.0)
    fail("border_pitches = " + std::to_string(border_pitches) + "; expected a finite value >= 0");
  if (!std::isfinite(model_sigma_um) || model_sigma_um < 0.0)
    fail("model_sigma_um = " + std::to_string(model_sigma_um) + "; expected a finite value >= 0 um");
}

const char* NeedleTipFitCodeName(NeedleTipFitCode code) {
  switch (code) {
    case NeedleTipFitCode::kOk:
      return "ok";
    case NeedleTipFitCode::kNoShaft:
      return "no_shaft";
    case NeedleTipFitCode::kLowContrast:
      return "low_contrast";
    case NeedleTipFitCode::kTipAtBorder:
      return "tip_at_border";
    case NeedleTipFitCode::kBadPrior:
      return "bad_prior";
  }
  return "unknown";
}

NeedleTipFit FitNeedleTip(const Volume& volume, const Eigen::Vector3d& prior_tip_V_um,
                          const Eigen::Vector3d& prior_axis_V, const NeedleTipFitOptions& options,
                          NeedleTipFitScratch* scratch, const NeedleFootprintGate* gate) {
  options.Validate();
  NeedleTipFit fit;
  const VolumeGeometry& g = volume.geometry();
  const Eigen::Vector2d axis_xy(prior_axis_V.x(), prior_axis_V.y());
  if (!prior_tip_V_um.allFinite() || !prior_axis_V.allFinite() || axis_xy.norm() < 0.1 || g.ascan_count < 2 ||
      g.bscan_count < 2 || g.samples_per_ascan < 4) {
    return Failed(fit, NeedleTipFitCode::kBadPrior,
                  "the prior tip or axis is not finite, the axis is within 84 deg of vertical, or the volume "
                  "is smaller than 2 x 2 x 4 samples");
  }
  // Frame of the corridor: t along u (XY direction towards the tip), l along w (horizontal, lateral).
  const Eigen::Vector2d u = axis_xy.normalized();
  const Eigen::Vector2d w(-u.y(), u.x());
  const Eigen::Vector2d tip_xy = prior_tip_V_um.head<2>();
  const double slope_prior = prior_axis_V.z() / axis_xy.norm();  // dz / dt along the prior axis
  const double pitch_along = PitchAlong(g, u), pitch_lateral = PitchAlong(g, w);
  const double pitch_max = std::max(g.spacing_x_um, g.spacing_y_um);
  const double dz = g.spacing_z_um;
  const int K = g.samples_per_ascan;

  // The corridor's box of A-scans: from behind the prior tip to the volume's border along u.
  const Eigen::Vector4d extent = VolumeExtentXyUm(g);
  const double diagonal = std::hypot(extent[2] - extent[0], extent[3] - extent[1]) + pitch_max;
  const double R = std::max(options.corridor_half_width_um, 3.0 * pitch_max);
  const double behind = std::max(options.behind_um, 3.0 * pitch_max);
  double lo_x = std::numeric_limits<double>::infinity(), hi_x = -lo_x, lo_y = lo_x, hi_y = -lo_x;
  for (const double t : {-behind, diagonal}) {
    for (const double l : {-R, R}) {
      const Eigen::Vector2d c = tip_xy + t * u + l * w;
      lo_x = std::min(lo_x, c.x()), hi_x = std::max(hi_x, c.x());
      lo_y = std::min(lo_y, c.y()), hi_y = std::max(hi_y, c.y());
    }
  }
  const int i0 = std::clamp(static_cast<int>(std::floor(lo_x / g.spacing_x_um)), 0, g.ascan_count - 1);
  const int i1 = std::clamp(static_cast<int>(std::ceil(hi_x / g.spacing_x_um)), 0, g.ascan_count - 1);
  const int j0 = std::clamp(static_cast<int>(std::floor(lo_y / g.spacing_y_um)), 0, g.bscan_count - 1);
  const int j1 = std::clamp(static_cast<int>(std::ceil(hi_y / g.spacing_y_um)), 0, g.bscan_count - 1);
  const int ni = i1 - i0 + 1, nj = j1 - j0 + 1;
  scratch->box_i0 = i0, scratch->box_j0 = j0, scratch->box_ni = ni, scratch->box_nj = nj;
  auto cell = [&](int i, int j) { return static_cast<std::size_t>(j - j0) * ni + (i - i0); };
  auto depth_window = [&](double t, int* k_lo, int* k_hi) {
    const double z_axis = prior_tip_V_um.z() + slope_prior * t;
    *k_lo = std::clamp(static_cast<int>(std::floor((z_axis - options.depth_above_um) / dz)), 0, K - 1);
    *k_hi = std::clamp(static_cast<int>(std::ceil((z_axis + options.depth_below_um) / dz)), 0, K - 1);
  };
  // Depth range of the prior's windows over the corridor: where the noise is estimated.
  int k_min = K - 1, k_max = 0;
  for (const double t : {-behind, diagonal}) {
    int a, b;
    depth_window(t, &a, &b);
    k_min = std::min(k_min, a), k_max = std::max(k_max, b);
  }
  if (k_min > k_max)
    return Failed(fit, NeedleTipFitCode::kBadPrior, "the prior axis lies outside the volume's depth");

  // 1. Fixed-pattern suppression: per depth the background_quantile over a grid of present A-scans, and the
  // robust noise of the suppressed samples.
  std::vector<double>& background = scratch->background;
  background.assign(static_cast<std::size_t>(K), 0.0);
  std::vector<float>& values = scratch->values;
  const int step_i = std::max(1, g.ascan_count / 24), step_j = std::max(1, g.bscan_count / 16);
  std::vector<std::size_t>& grid = scratch->grid;  // about 24 x 16 offsets
  grid.clear();
  for (int j = 0; j < g.bscan_count; j += step_j) {
    if (!volume.bscan_present(j)) continue;
    for (int i = 0; i < g.ascan_count; i += step_i) grid.push_back(g.ascan_offset(i, j));
  }
  if (grid.empty()) return Failed(fit, NeedleTipFitCode::kBadPrior, "every B-scan of the volume is lost");
  // Rows are computed when first needed (the windows actually examined; the footprint's growth may
  // follow the needle outside the prior's windows): [ready_lo, ready_hi] is the computed interval.
  int ready_lo = 0, ready_hi = -1;
  std::vector<float>& row = scratch->row;  // compute_row's own scratch: it runs inside examine()
  auto compute_row = [&](int k) {
    row.clear();
    for (const std::size_t offset : grid) row.push_back(Sample(volume, offset + static_cast<std::size_t>(k)));
    auto q = row.begin() + static_cast<std::ptrdiff_t>(options.background_quantile * (row.size() - 1));
    std::nth_element(row.begin(), q, row.end());
    background[static_cast<std::size_t>(k)] = *q;
  };
  auto ensure_rows = [&](int a, int b) {
    if (ready_hi < ready_lo) {
      for (int k = a; k <= b; ++k) compute_row(k);
      ready_lo = a, ready_hi = b;
      return;
    }
    for (int k = a; k < ready_lo; ++k) compute_row(k);
    for (int k = ready_hi + 1; k <= b; ++k) compute_row(k);
    ready_lo = std::min(ready_lo, a), ready_hi = std::max(ready_hi, b);
  };
  // The noise of the suppressed samples over the prior's windows along the corridor (every k_stride-th
  // row: at most 64 rows computed here, outside the ready interval).
  const int k_stride = std::max(1, (k_max - k_min + 1) / 64);
  values.clear();
  for (int k = k_min; k <= k_max; k += k_stride) {
    compute_row(k);
    for (const std::size_t offset : grid)
      values.push_back(Sample(volume, offset + static_cast<std::size_t>(k)) -
                       static_cast<float>(background[static_cast<std::size_t>(k)]));
  }
  const double center = Median(&values);
  for (float& v : values) v = std::abs(v - static_cast<float>(center));
  // A floor of half a quantisation step: thresholded data (mostly exact zeros) has a MAD of 0.
  fit.noise_sigma = std::max(1.4826 * Median(&values), 0.5);

  // 2. Peak and top surface of an A-scan in the depth samples [k_lo, k_hi].
  std::vector<float>& amplitude = scratch->amplitude;
  std::vector<float>& top = scratch->top_um;
  amplitude.assign(static_cast<std::size_t>(ni) * nj, -1.0f);  // -1: not examined (or lost)
  top.assign(amplitude.size(), kNoSurface);
  // `below_tissue`: the footprint's growth, where a surface under tissue may continue the needle (the
  // reference shaft, which sets the needle's level, never takes one).
  auto examine = [&](int i, int j, int k_lo, int k_hi, bool below_tissue = false) {
    ensure_rows(k_lo, k_hi);
    const std::size_t offset = g.ascan_offset(i, j);
    const float peak = PeakLevel(volume, background, offset, k_lo, k_hi);
    const std::size_t c = cell(i, j);
    amplitude[c] = peak;
    top[c] = peak > 0.0f
                 ? static_cast<float>(TopSurfaceUm(volume, background, offset, k_lo, k_hi, 0.5f * peak, dz))
                 : kNoSurface;
    ++fit.corridor_ascans;
    if (options.require_shadow && !std::isnan(top[c]) && !Shadowed(volume, offset, top[c], dz, options)) {
      amplitude[c] = 0.0f;
      // The first surface from above is not the needle's (tissue goes on reflecting below it), but a needle
      // inside the retina lies below the ILM and the layers above it: in the growth, the next reflections
      // below are tried, each after the previous one's bright run, while they reach below_tissue_level of
      // the shaft's level (a needle's; the retina's own layers reach 0.01-0.15 of it under the background
      // suppression); the first that is dark below is the needle's surface. Never moves a surface up.
      double surface_um = top[c];
      for (int attempt = 0; below_tissue && attempt < 4; ++attempt) {
        int k = std::clamp(static_cast<int>(std::ceil(surface_um / dz)), k_lo, k_hi);
        while (k < k_hi &&
               Suppressed(volume, background, offset, k + 1) > Suppressed(volume, background, offset, k))
          ++k;
        const double level = Suppressed(volume, background, offset, k);
        while (k < k_hi && Suppressed(volume, background, offset, k + 1) >= 0.5 * level) ++k;
        const float next_peak = PeakLevel(volume, background, offset, k + 1, k_hi);
        if (!(next_peak > 0.0f && next_peak >= options.below_tissue_level * fit.shaft_level)) break;
        surface_um = TopSurfaceUm(volume, background, offset, k + 1, k_hi, 0.5f * next_peak, dz);
        if (std::isnan(surface_um)) break;
        if (Shadowed(volume, offset, surface_um, dz, options)) {
          top[c] = static_cast<float>(surface_um);
          amplitude[c] = next_peak;
          break;
        }
      }
    }
  };
  const double reference = std::max(options.reference_length_um, 3.0 * pitch_along);
  const double reference_half_width = std::max(1.5 * pitch_lateral, 50.0);
  auto along = [&](int i, int j) {
    return (Eigen::Vector2d(i * g.spacing_x_um, j * g.spacing_y_um) - tip_xy).dot(u);
  };
  auto across = [&](int i, int j) {
    return (Eigen::Vector2d(i * g.spacing_x_um, j * g.spacing_y_um) - tip_xy).dot(w);
  };
  auto in_reference = [&](int i, int j) {
    const double t = along(i, j);
    return t <= 0.0 && t >= -reference && std::abs(across(i, j)) <= reference_half_width;
  };
  const double contrast_floor = options.min_contrast_sigma * fit.noise_sigma;
  // The reference shaft behind the prior tip, in the prior's depth window: the needle's level.
  values.clear();
  for (int j = j0; j <= j1; ++j) {
    if (!volume.bscan_present(j)) continue;
    for (int i = i0; i <= i1; ++i) {
      if (!in_reference(i, j)) continue;
      int k_lo, k_hi;
      depth_window(along(i, j), &k_lo, &k_hi);
      examine(i, j, k_lo, k_hi);
      const float peak = amplitude[cell(i, j)];
      if (peak > contrast_floor) values.push_back(peak);
    }
  }
  if (values.empty()) {
    return Failed(fit, NeedleTipFitCode::kNoShaft,
                  "no A-scan within " + std::to_string(static_cast<int>(reference)) +
                      " um behind the prior tip shows a surface above the background noise (" +
                      std::to_string(fit.noise_sigma) + " x " + std::to_string(options.min_contrast_sigma) +
                      ")");
  }
  fit.shaft_level = Median(&values);
  if (!(fit.shaft_level > contrast_floor)) {
    return Failed(fit, NeedleTipFitCode::kLowContrast,
                  "the shaft's level " + std::to_string(fit.shaft_level) + " is not above " +
                      std::to_string(contrast_floor) + " (the background noise x min_contrast_sigma)");
  }

  // 3. The footprint: one region grown from the reference shaft. Each new A-scan is examined in a depth
  // window around the top surface of the A-scan it was reached from (the needle may bend or taper away
  // from the prior's straight axis), within the corridor; gaps up to bridge_gap_um (at least two A-scans /
  // B-scans: a dropout in a thin tapered tip, a lost B-scan) do not cut it.
  const float footprint =
      static_cast<float>(std::max(contrast_floor, options.footprint_level * fit.shaft_level));
  std::vector<int>& region = scratch->region;
  std::vector<int>& stack = scratch->stack;
  region.assign(amplitude.size(), 0);
  std::vector<float>& window_center = scratch->window_center_um;
  window_center.assign(amplitude.size(), 0.0f);
  stack.clear();
  for (int j = j0; j <= j1; ++j) {
    for (int i = i0; i <= i1; ++i) {
      const std::size_t c = cell(i, j);
      if (amplitude[c] >= footprint && !std::isnan(top[c]) && in_reference(i, j)) {
        region[c] = 1;
        stack.push_back(static_cast<int>(c));
      }
    }
  }
  const int reach_i = std::max(2, static_cast<int>(std::ceil(options.bridge_gap_um / g.spacing_x_um)));
  const int reach_j = std::max(2, static_cast<int>(std::ceil(options.bridge_gap_um / g.spacing_y_um)));
  while (!stack.empty()) {
    const int c = stack.back();
    stack.pop_back();
    const int i = i0 + c % ni, j = j0 + c / ni;
    const double z_parent = top[static_cast<std::size_t>(c)];
    for (int dj = -reach_j; dj <= reach_j; ++dj) {
      const int jn = j + dj;
      if (jn < j0 || jn > j1 || !volume.bscan_present(jn)) continue;
      for (int di = -reach_i; di <= reach_i; ++di) {
        const int in = i + di;
        if (in < i0 || in > i1 || (di == 0 && dj == 0)) continue;
        const std::size_t n = cell(in, jn);
        if (region[n]) continue;
        // Examined again when reached from a surface at another depth: the first parent may have been a
        // speck of clutter above the needle.
        if (amplitude[n] < 0.0f || std::abs(window_center[n] - z_parent) > options.track_depth_um) {
          if (along(in, jn) < -behind || std::abs(across(in, jn)) > R) continue;
          if (gate != nullptr && !gate->Allows(in, jn)) continue;
          window_center[n] = static_cast<float>(z_parent);
          // The surface may step by the distance to the parent times the steepest surface slope, plus the
          // tracking margin.
          const double step_um =
              options.max_surface_slope * std::hypot(di * g.spacing_x_um, dj * g.spacing_y_um) +
              options.track_depth_um;
          const int k_lo = std::clamp(static_cast<int>(std::floor((z_parent - step_um) / dz)), 0, K - 1);
          const int k_hi = std::clamp(static_cast<int>(std::ceil((z_parent + step_um) / dz)), 0, K - 1);
          examine(in, jn, k_lo, k_hi, /*below_tissue=*/true);
        }
        if (!(amplitude[n] >= footprint) || std::isnan(top[n])) continue;
        region[n] = 1;
        stack.push_back(static_cast<int>(n));
      }
    }
  }
  // Surface coherence: a needle's top surface changes little between neighbouring A-scans, by at most its
  // slope times their distance; a footprint grown through noise or clutter jumps anywhere inside the
  // tracking window. Median |step| of the top surface between 4-neighbours in the region, per grid axis,
  // against max_surface_slope x pitch + two depth samples; the better axis counts (along x it is the
  // A-scan pitch, fine enough to tell a surface from noise whichever way the needle runs).
  int pairs = 0;
  for (int axis = 0; axis < 2; ++axis) {
    values.clear();
    for (int j = j0; j + axis <= j1; ++j) {
      for (int i = i0; i + (1 - axis) <= i1; ++i) {
        const std::size_t a = cell(i, j), b = cell(i + (1 - axis), j + axis);
        if (region[a] && region[b] && !std::isnan(top[a]) && !std::isnan(top[b]))
          values.push_back(std::abs(top[a] - top[b]));
      }
    }
    pairs += static_cast<int>(values.size());
    if (values.size() < kMinSurfacePairs) continue;
    const double step = Median(&values);
    (axis == 0 ? fit.surface_step_x_um : fit.surface_step_y_um) = step;
    const double pitch = axis == 0 ? g.spacing_x_um : g.spacing_y_um;
    fit.surface_incoherence =
        std::min(fit.surface_incoherence, step / (options.max_surface_slope * pitch + 2.0 * dz));
  }
  if (!std::isfinite(fit.surface_incoherence)) {
    return Failed(fit, NeedleTipFitCode::kNoShaft,
                  "the footprint grown from the shaft has " + std::to_string(pairs) +
                      " pairs of neighbouring A-scans, fewer than " + std::to_string(kMinSurfacePairs) +
                      " along either grid axis: too small for a needle's surface");
  }
  if (fit.surface_incoherence > options.max_surface_incoherence) {
    return Failed(fit, NeedleTipFitCode::kNoShaft,
                  "the footprint's top surface jumps by a median " + std::to_string(fit.surface_step_x_um) +
                      " / " + std::to_string(fit.surface_step_y_um) +
                      " um between neighbouring A-scans along x / y, " +
                      std::to_string(fit.surface_incoherence) + " x what a surface can change by (at most " +
                      std::to_string(options.max_surface_incoherence) +
                      "): grown through noise or clutter, not a needle");
  }
  // The region's front A-scan, and its principal direction.
  double t_front = -std::numeric_limits<double>::infinity();
  double m0 = 0.0;
  Eigen::Vector2d m1 = Eigen::Vector2d::Zero();
  Eigen::Matrix2d m2 = Eigen::Matrix2d::Zero();
  for (int j = j0; j <= j1; ++j) {
    for (int i = i0; i <= i1; ++i) {
      const std::size_t c = cell(i, j);
      if (!region[c]) continue;
      ++fit.footprint_ascans;
      t_front = std::max(t_front, along(i, j));
      const Eigen::Vector2d p(i * g.spacing_x_um, j * g.spacing_y_um);
      m0 += amplitude[c], m1 += amplitude[c] * p, m2 += amplitude[c] * p * p.transpose();
    }
  }
  if (m0 > 0.0) {
    const Eigen::Vector2d mean = m1 / m0;
    const Eigen::Matrix2d scatter = m2 / m0 - mean * mean.transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eigen(scatter);
    Eigen::Vector2d axis = eigen.eigenvectors().col(1);
    if (axis.dot(u) < 0.0) axis = -axis;
    if (axis.allFinite()) fit.footprint_axis_xy = axis.normalized();
  }
  // Any region A-scan within the border margin near the front: the needle may go on outside.
  const double front_zone = std::max(options.front_length_um, 3.0 * pitch_along);
  for (int j = j0; j <= j1; ++j) {
    for (int i = i0; i <= i1; ++i) {
      if (!region[cell(i, j)] || along(i, j) < t_front - pitch_max) continue;
      const double b = options.border_pitches;
      if (i < b || i > g.ascan_count - 1 - b || j < b || j > g.bscan_count - 1 - b) {
        return Failed(fit, NeedleTipFitCode::kTipAtBorder,
                      "the needle's footprint reaches the volume's border at A-scan (" + std::to_string(i) +
                          ", " + std::to_string(j) + "): the tip may be outside");
      }
    }
  }

  // 4. The end along the axis: the region's amplitude map sampled along lines parallel to u.
  auto map_at = [&](const Eigen::Vector2d& p) -> double {  // bilinear, region only, 0 elsewhere
    const double fi = p.x() / g.spacing_x_um, fj = p.y() / g.spacing_y_um;
    const int ia = static_cast<int>(std::floor(fi)), ja = static_cast<int>(std::floor(fj));
    const double ai = fi - ia, aj = fj - ja;
    double sum = 0.0;
    for (int dj = 0; dj <= 1; ++dj) {
      for (int di = 0; di <= 1; ++di) {
        const int ii = ia + di, jj = ja + dj;
        if (ii < i0 || ii > i1 || jj < j0 || jj > j1) continue;
        const std::size_t c = cell(ii, jj);
        if (!region[c]) continue;
        sum += (di ? ai : 1.0 - ai) * (dj ? aj : 1.0 - aj) * amplitude[c];
      }
    }
    return sum;
  };
  // Lateral extent of the front part.
  double l_lo = std::numeric_limits<double>::infinity(), l_hi = -l_lo;
  for (int j = j0; j <= j1; ++j) {
    for (int i = i0; i <= i1; ++i) {
      if (!region[cell(i, j)] || along(i, j) < t_front - front_zone - pitch_max) continue;
      l_lo = std::min(l_lo, across(i, j)), l_hi = std::max(l_hi, across(i, j));
    }
  }
  l_lo -= pitch_lateral, l_hi += pitch_lateral;
  const double h_t = 0.25 * std::min(g.spacing_x_um, g.spacing_y_um);
  const double h_l = 0.5 * std::min(g.spacing_x_um, g.spacing_y_um);
  const int lines = std::min(400, static_cast<int>(std::ceil((l_hi - l_lo) / h_l)) + 1);
  const double line_step = lines > 1 ? (l_hi - l_lo) / (lines - 1) : 0.0;
  const double t_start = t_front - front_zone - pitch_along, t_stop = t_front + 2.0 * pitch_along;
  const int steps = std::min(4000, static_cast<int>(std::ceil((t_stop - t_start) / h_t)) + 1);
  const double step = (t_stop - t_start) / std::max(steps - 1, 1);
  std::vector<double>& profile = scratch->profile;
  profile.assign(static_cast<std::size_t>(steps), 0.0);
  for (int s = 0; s < steps; ++s) {
    const double t = t_start + s * step;
    for (int m = 0; m < lines; ++m)
      profile[static_cast<std::size_t>(s)] =
          std::max(profile[static_cast<std::size_t>(s)], map_at(tip_xy + t * u + (l_lo + m * line_step) * w));
  }
  // The front part's level: median of the profile over the front zone behind the region's front A-scan.
  values.clear();
  for (int s = 0; s < steps; ++s) {
    const double t = t_start + s * step;
    if (t >= t_front - front_zone && t <= t_front)
      values.push_back(static_cast<float>(profile[static_cast<std::size_t>(s)]));
  }
  fit.front_level = Median(&values);
  const double end_threshold = options.end_level * fit.front_level;
  int last = -1;
  for (int s = 0; s < steps; ++s) {
    if (t_start + s * step < t_front - front_zone) continue;
    if (profile[static_cast<std::size_t>(s)] >= end_threshold) last = s;
  }
  if (last < 0) return Failed(fit, NeedleTipFitCode::kNoShaft, "the needle's front part has no level");
  double t_end = t_start + last * step;
  double edge_slope = 0.0;  // |dP/dt| at the crossing, sample units per um
  if (last + 1 < steps) {
    const double p0 = profile[static_cast<std::size_t>(last)],
                 p1 = profile[static_cast<std::size_t>(last) + 1];
    if (p0 > p1) t_end += step * (p0 - end_threshold) / (p0 - p1);
    edge_slope = std::abs(p0 - p1) / step;
  }
  // Lateral position: the amplitude-weighted centre of the lines just behind the end.
  double weight_sum = 0.0, l_sum = 0.0;
  const double t_probe = t_end - 0.5 * pitch_along;
  for (int m = 0; m < lines; ++m) {
    const double l = l_lo + m * line_step;
    const double a = map_at(tip_xy + t_probe * u + l * w);
    if (a < end_threshold) continue;
    weight_sum += a - end_threshold;
    l_sum += (a - end_threshold) * l;
  }
  const double l_tip = weight_sum > 0.0 ? l_sum / weight_sum : 0.5 * (l_lo + l_hi);

  // Depth: the top surface of the region's A-scans near the end, a line z = z0 + slope (t - t_end) fitted
  // by iteratively reweighted least squares (weights = amplitude x Huber at 1.5 robust sigmas, at least two
  // samples): a top surface taken from clutter above the needle does not pull it.
  std::vector<Eigen::Vector3d>& near_points = scratch->near_points;  // (t - t_end, z, amplitude)
  near_points.clear();
  const double near_lateral = std::max(pitch_lateral, 0.25 * (l_hi - l_lo));
  for (int j = j0; j <= j1; ++j) {
    for (int i = i0; i <= i1; ++i) {
      const std::size_t c = cell(i, j);
      const double t = along(i, j) - t_end;
      if (!region[c] || t < -front_zone || t > pitch_along || std::abs(across(i, j) - l_tip) > near_lateral)
        continue;
      if (!std::isnan(top[c])) near_points.emplace_back(t, top[c], amplitude[c]);
    }
  }
  const int near = static_cast<int>(near_points.size());
  if (near == 0) return Failed(fit, NeedleTipFitCode::kNoShaft, "no top surface near the end");
  double slope = 0.0, z0 = 0.0, residual2 = 0.0, scale = std::numeric_limits<double>::infinity();
  for (int iteration = 0; iteration < 4; ++iteration) {
    double sw = 0.0, st = 0.0, sz = 0.0, stt = 0.0, stz = 0.0;
    for (const Eigen::Vector3d& p : near_points) {
      const double r = std::abs(p.y() - (z0 + slope * p.x()));
      const double weight = p.z() * (iteration == 0 || r <= scale ? 1.0 : scale / r);
      sw += weight, st += weight * p.x(), sz += weight * p.y(), stt += weight * p.x() * p.x(),
          stz += weight * p.x() * p.y();
    }
    if (!(sw > 0.0)) break;
    slope = 0.0;
    z0 = sz / sw;
    const double variance_t = stt / sw - (st / sw) * (st / sw);
    if (near >= 3 && variance_t > 0.25 * pitch_along * pitch_along) {
      slope = std::clamp((stz / sw - (st / sw) * (sz / sw)) / variance_t, -kMaxFrontSlope, kMaxFrontSlope);
      z0 = sz / sw - slope * st / sw;
    }
    values.clear();
    residual2 = 0.0;
    for (const Eigen::Vector3d& p : near_points) {
      const double r = p.y() - (z0 + slope * p.x());
      values.push_back(static_cast<float>(std::abs(r)));
      residual2 += r * r;
    }
    residual2 /= near;
    scale = std::max(1.5 * 1.4826 * Median(&values), 2.0 * dz);
  }
  // The robust residual's variance (inliers), not the clutter's.
  residual2 = std::min(residual2, scale * scale);

  FitElevation(g, i0, j0, i1, j1, region, top, along, across, t_end, l_tip, near_lateral, options,
               &scratch->shaft_points, &values, &fit);

  const Eigen::Vector2d xy = tip_xy + t_end * u + l_tip * w;
  fit.p_VN_um = {xy.x(), xy.y(), z0};
  fit.moved_along_um = (fit.p_VN_um - prior_tip_V_um).dot(prior_axis_V);

  for (int k = ready_lo; k <= ready_hi; ++k)
    fit.suppressed_rows += background[static_cast<std::size_t>(k)] - center > 3.0 * fit.noise_sigma ? 1 : 0;

  // 5. Covariance in (u, w, z), then in V.
  const double sigma_edge = edge_slope > 0.0 ? fit.noise_sigma / edge_slope : pitch_along;
  const double var_t = pitch_along * pitch_along / 12.0 + sigma_edge * sigma_edge;
  const double var_l = pitch_lateral * pitch_lateral / 12.0;
  const double var_z = dz * dz / 12.0 + residual2 / std::max(near, 1) + slope * slope * var_t;
  Eigen::Matrix3d local = Eigen::Matrix3d::Zero();
  local(0, 0) = var_t;
  local(1, 1) = var_l;
  local(2, 2) = var_z;
  local(0, 2) = local(2, 0) = slope * var_t;
  local += options.model_sigma_um * options.model_sigma_um * Eigen::Matrix3d::Identity();
  local *= options.covariance_scale * options.covariance_scale;
  Eigen::Matrix3d M;
  M.col(0) << u.x(), u.y(), 0.0;
  M.col(1) << w.x(), w.y(), 0.0;
  M.col(2) << 0.0, 0.0, 1.0;
  fit.covariance_um2 = M * local * M.transpose();
  fit.sigma_needle_um = local.diagonal().cwiseSqrt();
  fit.code = NeedleTipFitCode::kOk;
  return fit;
}

}  // namespace ioct::host
