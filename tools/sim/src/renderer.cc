#include "ioct/sim/renderer.h"

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <thread>

#include "ioct/proto/check.h"
#include "ioct/sim/ascan_profile.h"
#include "ioct/sim/needle_geometry.h"
#include "ioct/sim/random_streams.h"
#include "ioct/sim/tissue_model.h"

namespace ioct::sim {
namespace {

constexpr int kTableBits = 12;
constexpr int kTableSize = 1 << kTableBits;
constexpr std::uint64_t kTableMask = kTableSize - 1;
constexpr int kLogLutShift = 17;  // float bits >> 17: 8 exponent bits and 6 mantissa bits
constexpr int kLogLutSize = 1 << (31 - kLogLutShift);
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Inverse of the standard normal CDF by bisection on erfc (only at table construction).
double InverseNormalCdf(double p) {
  double low = -9.0, high = 9.0;
  for (int n = 0; n < 80; ++n) {
    const double mid = 0.5 * (low + high);
    (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? low : high) = mid;
  }
  return 0.5 * (low + high);
}

// Quantile tables indexed by 12 random bits: a complex Gaussian component (variance 1/2) and a unit-mean
// exponential. Immutable after first use.
struct Tables {
  std::array<float, kTableSize> gaussian;
  std::array<float, kTableSize> exponential;
  Tables() {
    for (int n = 0; n < kTableSize; ++n) {
      const double p = (n + 0.5) / kTableSize;
      gaussian[n] = static_cast<float>(InverseNormalCdf(p) * std::sqrt(0.5));
      exponential[n] = static_cast<float>(-std::log(1.0 - p));
    }
  }
};
const Tables& GetTables() {
  static const Tables tables;
  return tables;
}

// Fills out[0 .. count) with table entries picked by 12-bit random indices, five per 64-bit draw.
void DrawFromTable(Xoshiro256* random, const float* table, float* out, int count) {
  int k = 0;
  for (; k + 5 <= count; k += 5) {
    std::uint64_t bits = random->Next();
    for (int t = 0; t < 5; ++t, bits >>= kTableBits) out[k + t] = table[bits & kTableMask];
  }
  for (std::uint64_t bits = random->Next(); k < count; ++k, bits >>= kTableBits)
    out[k] = table[bits & kTableMask];
}

// Everything shared by the workers, computed once per render.
struct Context {
  const SceneParameters& scene;
  TissueModel tissue;
  NeedleGeometry needle;
  SceneMedia media;
  std::vector<float> gain{};        // per sample: roll-off x focus
  std::vector<float> psf{};         // axial kernel, odd length
  std::vector<std::uint8_t> lut{};  // float bits >> kLogLutShift -> u8
  std::vector<double> axial_offset_um{};
  float noise_floor = 1.0f;
  float rho_x = 0.0f, sigma_x = 1.0f;  // lateral AR(1) of the speckle field
  std::vector<float> speckle_taps{};   // axial moving-average kernel of the speckle field, unit energy
  int looks = 1;
  int mirror_centre2 = -1;  // 2 * zero-delay sample, -1 when no mirror
  float mirror_gain = 0.0f;
};

std::vector<double> AxialOffsets(const SceneParameters& scene) {
  std::vector<double> offsets(static_cast<std::size_t>(scene.geometry.bscan_count), 0.0);
  if (scene.imaging.axial_motion_um <= 0.0) return offsets;
  Xoshiro256 random(scene.seed, RandomEffect::kAxialMotion, 0);
  for (std::size_t j = 1; j < offsets.size(); ++j) {
    offsets[j] = offsets[j - 1] + scene.imaging.axial_motion_um * random.Normal();
  }
  return offsets;
}

Context MakeContext(const SceneParameters& scene) {
  Context c{.scene = scene,
            .tissue = TissueModel(scene),
            .needle = NeedleGeometry(scene.needle),
            .media = MakeSceneMedia(scene)};
  const ImagingParameters& m = scene.imaging;
  const host::VolumeGeometry& g = scene.geometry;
  c.gain.resize(static_cast<std::size_t>(g.samples_per_ascan));
  for (int k = 0; k < g.samples_per_ascan; ++k) {
    const double z_um = k * g.spacing_z_um;
    const double from_zero = (z_um - m.zero_delay_depth_um) / m.rolloff_6db_depth_um;
    const double rolloff = std::pow(10.0, -0.6 * from_zero * from_zero);  // -6 dB at the 6 dB depth
    const double focus_offset = (z_um - m.focus_depth_um) / m.focus_rayleigh_range_um;
    c.gain[k] = static_cast<float>(rolloff / (1.0 + focus_offset * focus_offset));
  }
  const double sigma_samples = m.axial_resolution_um / 2.3548 / g.spacing_z_um;
  const int radius = std::min(8, static_cast<int>(std::ceil(2.5 * sigma_samples)));
  c.psf.assign(static_cast<std::size_t>(2 * radius + 1), 0.0f);
  double sum = 0.0;
  for (int t = -radius; t <= radius; ++t) {
    const double w =
        sigma_samples > 1e-6 ? std::exp(-0.5 * t * t / (sigma_samples * sigma_samples)) : (t == 0);
    c.psf[t + radius] = static_cast<float>(w);
    sum += w;
  }
  for (float& w : c.psf) w = static_cast<float>(w / sum);
  c.lut.resize(kLogLutSize);
  const double range_db = m.display_max_db - m.display_min_db;
  for (int t = 0; t < kLogLutSize; ++t) {
    const std::uint32_t bits = (static_cast<std::uint32_t>(t) << kLogLutShift) | (1u << (kLogLutShift - 1));
    const float value = std::bit_cast<float>(bits);
    const double db = value > 0.0f && std::isfinite(value) ? 10.0 * std::log10(value) : -1e9;
    const double level = std::round((db - m.display_min_db) / range_db * 255.0);
    c.lut[t] = static_cast<std::uint8_t>(std::clamp(level, 0.0, 255.0));
  }
  c.axial_offset_um = AxialOffsets(scene);
  c.noise_floor = static_cast<float>(std::pow(10.0, m.noise_floor_db / 10.0));
  c.rho_x = m.speckle_grain_x_um > 0.0 ? static_cast<float>(std::exp(-g.spacing_x_um / m.speckle_grain_x_um))
                                       : 0.0f;
  c.sigma_x = std::sqrt(1.0f - c.rho_x * c.rho_x);
  // Axial correlation: Gaussian moving average of white complex noise, sigma = grain / spacing samples.
  const double grain_samples = m.speckle_grain_z_um / g.spacing_z_um;
  const int speckle_radius = std::min(6, static_cast<int>(std::ceil(2.0 * grain_samples)));
  double energy = 0.0;
  for (int t = -speckle_radius; t <= speckle_radius; ++t) {
    const double w =
        grain_samples > 1e-6 ? std::exp(-0.5 * t * t / (grain_samples * grain_samples)) : (t == 0);
    c.speckle_taps.push_back(static_cast<float>(w));
    energy += w * w;
  }
  for (float& w : c.speckle_taps) w = static_cast<float>(w / std::sqrt(energy));
  c.looks = m.speckle_model == SpeckleModel::kGamma ? m.speckle_looks : 1;
  if (m.mirror_artifact) {
    c.mirror_centre2 = static_cast<int>(std::lround(2.0 * m.zero_delay_depth_um / g.spacing_z_um));
    c.mirror_gain = static_cast<float>(std::pow(10.0, m.mirror_gain_db / 10.0));
  }
  return c;
}

struct Scratch {
  std::vector<float> profile, blurred;
  std::vector<float> field_re, field_im;  // looks x samples: speckle field of the previous A-scan
  std::vector<float> intensity;
  std::vector<float> padded;  // profile with PSF-radius zeros on both sides
  std::vector<float> white_re, white_im, w_re, w_im, noise;
  int previous_lo = 0, previous_hi = 0;  // speckle range of the previous A-scan
  AScanMedia media;
};

float Optical(const AScanAnatomy& anatomy, double z_um, double n, double spacing_z_um) {
  return static_cast<float>(anatomy.OpticalFromGeometric(z_um, n) / spacing_z_um);
}

void RenderBScan(const Context& c, int j, Scratch* s, host::Volume* out, GroundTruth* truth) {
  const SceneParameters& scene = c.scene;
  const host::VolumeGeometry& g = scene.geometry;
  const int samples = g.samples_per_ascan;
  const double n = scene.refractive_index;
  const Tables& tables = GetTables();
  Xoshiro256 speckle(scene.seed, RandomEffect::kSpeckle, static_cast<std::uint64_t>(j));
  Xoshiro256 noise(scene.seed, RandomEffect::kNoise, static_cast<std::uint64_t>(j));
  const int speckle_taps = static_cast<int>(c.speckle_taps.size());
  const bool u8 = scene.imaging.sample_type == host::SampleType::kUint8;
  const int radius = static_cast<int>(c.psf.size() / 2);
  const double range_db = scene.imaging.display_max_db - scene.imaging.display_min_db;
  AScanAnatomy anatomy;
  for (int i = 0; i < g.ascan_count; ++i) {
    const double x_um = i * g.spacing_x_um;
    const double y_um = j * g.spacing_y_um;
    const NeedleHit hit = scene.needle.present ? c.needle.Intersect(x_um, y_um) : NeedleHit{};
    c.tissue.Evaluate(x_um, y_um, c.axial_offset_um[static_cast<std::size_t>(j)], &anatomy);
    BuildAScanMedia(scene, c.media, anatomy, hit, &s->media);
    RenderMeanProfile(s->media, g.spacing_z_um, s->profile);

    if (truth) {
      const std::size_t a = static_cast<std::size_t>(j) * g.ascan_count + i;
      truth->vitreous_surface_k[a] =
          anatomy.has_vitreous ? Optical(anatomy, anatomy.vitreous_surface_um, n, g.spacing_z_um) : kNaN;
      if (anatomy.has_retina) {
        truth->ilm_k[a] = Optical(anatomy, anatomy.boundary_um[0], n, g.spacing_z_um);
        truth->rpe_top_k[a] = Optical(anatomy, anatomy.boundary_um[c.media.rpe_layer], n, g.spacing_z_um);
        truth->bruch_k[a] = Optical(anatomy, anatomy.boundary_um[anatomy.layer_count], n, g.spacing_z_um);
      }
      if (hit.hit) {
        truth->needle_top_k[a] = Optical(anatomy, hit.enter_um, n, g.spacing_z_um);
        truth->needle_bottom_k[a] = Optical(anatomy, hit.exit_um, n, g.spacing_z_um);
      }
    }

    // Gains, axial PSF, mirror image.
    float* profile = s->profile.data();
    float* blurred = s->blurred.data();
    // profile has `radius` zero samples before and after the A-scan, so the PSF needs no clamping.
    float* padded = s->padded.data();
    for (int k = 0; k < samples; ++k) padded[k + radius] = profile[k] * c.gain[k];
    const float* psf = c.psf.data();
    const int psf_taps = 2 * radius + 1;
    // Tap-outer loops vectorise over k.
    std::fill(blurred, blurred + samples, 0.0f);
    for (int t = 0; t < psf_taps; ++t) {
      const float h = psf[t];
      const float* in = padded + t;
      for (int k = 0; k < samples; ++k) blurred[k] += h * in[k];
    }
    const float* mean = blurred;
    if (c.mirror_centre2 >= 0) {
      for (int k = 0; k < samples; ++k) {
        const int m = c.mirror_centre2 - k;
        profile[k] = blurred[k] + (m >= 0 && m < samples ? c.mirror_gain * blurred[m] : 0.0f);
      }
      mean = profile;
    }

    // Speckle: complex Gaussian field, moving average along k (w), AR(1) along i (field), per look.
    // Only over [lo, hi), where the mean signal is not negligible next to the noise floor; a sample that
    // was outside the previous A-scan's range starts a fresh (stationary) field value.
    const float negligible = 1e-3f * c.noise_floor;
    int lo = 0, hi = samples;
    while (lo < samples && mean[lo] <= negligible) ++lo;
    while (hi > lo && mean[hi - 1] <= negligible) --hi;
    if (i == 0) s->previous_lo = s->previous_hi = 0;
    const int keep_lo = std::min(hi, std::max(lo, s->previous_lo));
    const int keep_hi = std::max(keep_lo, std::min(hi, s->previous_hi));
    s->previous_lo = lo;
    s->previous_hi = hi;
    float* intensity = s->intensity.data();
    std::fill(intensity, intensity + samples, 0.0f);
    float* white_re = s->white_re.data();
    float* white_im = s->white_im.data();
    const float* taps = c.speckle_taps.data();
    const int span = hi - lo;
    for (int look = 0; look < c.looks && span > 0; ++look) {
      float* field_re = s->field_re.data() + static_cast<std::size_t>(look) * samples;
      float* field_im = s->field_im.data() + static_cast<std::size_t>(look) * samples;
      DrawFromTable(&speckle, tables.gaussian.data(), white_re, span + speckle_taps - 1);
      DrawFromTable(&speckle, tables.gaussian.data(), white_im, span + speckle_taps - 1);
      float* w_re = s->w_re.data() - lo;  // indexed by absolute k in [lo, hi)
      float* w_im = s->w_im.data() - lo;
      std::fill(w_re + lo, w_re + hi, 0.0f);
      std::fill(w_im + lo, w_im + hi, 0.0f);
      for (int t = 0; t < speckle_taps; ++t) {
        const float h = taps[t];
        const float* in_re = white_re + t - lo;
        const float* in_im = white_im + t - lo;
        for (int k = lo; k < hi; ++k) {
          w_re[k] += h * in_re[k];
          w_im[k] += h * in_im[k];
        }
      }
      std::copy(w_re + lo, w_re + keep_lo, field_re + lo);
      std::copy(w_im + lo, w_im + keep_lo, field_im + lo);
      for (int k = keep_lo; k < keep_hi; ++k) {
        field_re[k] = c.rho_x * field_re[k] + c.sigma_x * w_re[k];
        field_im[k] = c.rho_x * field_im[k] + c.sigma_x * w_im[k];
      }
      std::copy(w_re + keep_hi, w_re + hi, field_re + keep_hi);
      std::copy(w_im + keep_hi, w_im + hi, field_im + keep_hi);
      for (int k = lo; k < hi; ++k) intensity[k] += field_re[k] * field_re[k] + field_im[k] * field_im[k];
    }
    float* noise_floor = s->noise.data();
    DrawFromTable(&noise, tables.exponential.data(), noise_floor, samples);
    const float per_look = 1.0f / static_cast<float>(c.looks);
    const std::size_t offset = g.ascan_offset(i, j);
    if (u8) {
      std::uint8_t* voxels = out->u8().data() + offset;
      for (int k = 0; k < samples; ++k) {
        const float value = mean[k] * intensity[k] * per_look + c.noise_floor * noise_floor[k];
        voxels[k] = c.lut[std::bit_cast<std::uint32_t>(value) >> kLogLutShift];
      }
    } else {
      std::uint16_t* voxels = out->u16().data() + offset;
      for (int k = 0; k < samples; ++k) {
        const float value = mean[k] * intensity[k] * per_look + c.noise_floor * noise_floor[k];
        const double level = (10.0 * std::log10(value) - scene.imaging.display_min_db) / range_db * 65535.0;
        voxels[k] = static_cast<std::uint16_t>(std::clamp(std::round(level), 0.0, 65535.0));
      }
    }
  }
}

}  // namespace

float GroundTruth::At(const std::vector<float>& map, int i, int j) const {
  const host::VolumeGeometry& g = scene.geometry;
  IOCT_CHECK(i >= 0 && i < g.ascan_count && j >= 0 && j < g.bscan_count &&
                 map.size() == static_cast<std::size_t>(g.ascan_count) * g.bscan_count,
             "GroundTruth::At(" + std::to_string(i) + ", " + std::to_string(j) + ") outside the maps");
  return map[static_cast<std::size_t>(j) * g.ascan_count + i];
}

bool GroundTruth::NeedleAt(int i, int j) const { return !std::isnan(At(needle_top_k, i, j)); }

void RenderOptions::Validate() const {
  if (threads < 1 || threads > 64) {
    throw std::invalid_argument("RenderOptions::Validate: threads = " + std::to_string(threads) +
                                "; expected 1 .. 64");
  }
}

std::vector<int> ChooseLostBScans(std::uint64_t seed, int bscan_count, double fraction) {
  const int count = std::clamp(static_cast<int>(std::lround(fraction * bscan_count)), 0, bscan_count);
  std::vector<int> order(static_cast<std::size_t>(bscan_count));
  std::iota(order.begin(), order.end(), 0);
  Xoshiro256 random(seed, RandomEffect::kLostBScans, 0);
  for (int n = 0; n < count; ++n) {  // partial Fisher-Yates
    const int pick = n + static_cast<int>(random.Below(static_cast<std::uint64_t>(bscan_count - n)));
    std::swap(order[n], order[pick]);
  }
  std::vector<int> lost(order.begin(), order.begin() + count);
  std::sort(lost.begin(), lost.end());
  return lost;
}

void RenderVolume(const SceneParameters& scene, host::Volume* out, GroundTruth* truth,
                  const RenderOptions& options) {
  scene.Validate();
  options.Validate();
  const auto start = std::chrono::steady_clock::now();
  const host::VolumeGeometry& g = scene.geometry;
  out->Reset(g, scene.imaging.sample_type);
  const Context context = MakeContext(scene);
  if (truth) {
    const std::size_t ascans = static_cast<std::size_t>(g.ascan_count) * g.bscan_count;
    for (auto* map : {&truth->vitreous_surface_k, &truth->ilm_k, &truth->rpe_top_k, &truth->bruch_k,
                      &truth->needle_top_k, &truth->needle_bottom_k}) {
      map->assign(ascans, kNaN);
    }
  }
  const int threads = std::min(options.threads, g.bscan_count);
  auto work = [&](int first) {
    Scratch scratch;
    const auto samples = static_cast<std::size_t>(g.samples_per_ascan);
    scratch.profile.resize(samples);
    scratch.blurred.resize(samples);
    scratch.intensity.resize(samples);
    scratch.padded.assign(samples + context.psf.size(), 0.0f);
    for (auto* buffer : {&scratch.white_re, &scratch.white_im})
      buffer->resize(samples + context.speckle_taps.size());
    for (auto* buffer : {&scratch.w_re, &scratch.w_im, &scratch.noise}) buffer->resize(samples);
    scratch.field_re.resize(samples * static_cast<std::size_t>(context.looks));
    scratch.field_im.resize(samples * static_cast<std::size_t>(context.looks));
    for (int j = first; j < g.bscan_count; j += threads) RenderBScan(context, j, &scratch, out, truth);
  };
  std::vector<std::thread> workers;
  for (int t = 1; t < threads; ++t) workers.emplace_back(work, t);
  work(0);
  for (std::thread& worker : workers) worker.join();

  const std::vector<int> lost =
      ChooseLostBScans(scene.seed, g.bscan_count, scene.imaging.lost_bscan_fraction);
  const std::size_t bscan_bytes = static_cast<std::size_t>(g.ascan_count) * g.samples_per_ascan *
                                  host::SampleBytes(scene.imaging.sample_type);
  for (int j : lost) {
    std::uint8_t* frame = out->bytes().data() + static_cast<std::size_t>(j) * bscan_bytes;
    if (scene.imaging.lost_bscan_fill == LostBScanFill::kRepeat && j > 0) {
      std::memcpy(frame, frame - bscan_bytes, bscan_bytes);
    } else {
      std::memset(frame, 0, bscan_bytes);
    }
    out->set_bscan_present(j, false);
  }

  if (truth) {
    truth->scene = scene;
    truth->lost_bscans = lost;
    truth->axial_offset_um = context.axial_offset_um;
    const Eigen::Vector3d& tip = scene.needle.p_VN_um;
    const int j_tip =
        std::clamp(static_cast<int>(std::lround(tip.y() / g.spacing_y_um)), 0, g.bscan_count - 1);
    AScanAnatomy anatomy;
    context.tissue.Evaluate(tip.x(), tip.y(), context.axial_offset_um[static_cast<std::size_t>(j_tip)],
                            &anatomy);
    truth->p_VN_um = tip;
    truth->tip_optical_depth_um = anatomy.OpticalFromGeometric(tip.z(), scene.refractive_index);
    truth->tip_voxel = {tip.x() / g.spacing_x_um, tip.y() / g.spacing_y_um,
                        truth->tip_optical_depth_um / g.spacing_z_um};
    truth->theta_z_rad = scene.needle.theta_z_rad;
    truth->theta_y_rad = scene.needle.theta_y_rad;
    truth->theta_y_optical_rad = tip.z() > anatomy.first_interface_um
                                     ? std::atan(scene.refractive_index * std::tan(scene.needle.theta_y_rad))
                                     : scene.needle.theta_y_rad;
    truth->contact_state = context.tissue.contact_state();
    truth->indentation_depth_um = context.tissue.indentation_depth_um();
    truth->render_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
}

}  // namespace ioct::sim
