#include "ioct/sim/scene_parameters.h"

#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "ioct/sim/random_streams.h"

namespace ioct::sim {
namespace {

[[noreturn]] void Reject(const std::string& field, double value, const std::string& expected) {
  std::ostringstream message;
  message << "SceneParameters: " << field << " = " << value << "; expected " << expected;
  throw std::invalid_argument(message.str());
}

void CheckRange(const std::string& field, double value, double low, double high, const std::string& unit) {
  if (!std::isfinite(value) || value < low || value > high) {
    std::ostringstream expected;
    expected << low << " .. " << high << (unit.empty() ? "" : " ") << unit;
    Reject(field, value, expected.str());
  }
}

void CheckPositive(const std::string& field, double value, const std::string& unit) {
  if (!std::isfinite(value) || value <= 0.0) Reject(field, value, "a finite value > 0 " + unit);
}

template <typename Enum>
Enum ParseName(const std::string& text, std::initializer_list<std::pair<const char*, Enum>> names,
               const char* what) {
  std::string accepted;
  for (const auto& [name, value] : names) {
    if (text == name) return value;
    accepted += (accepted.empty() ? "" : ", ") + std::string(name);
  }
  throw std::invalid_argument(std::string(what) + " '" + text + "': accepted " + accepted);
}

}  // namespace

const char* SceneKindName(SceneKind kind) { return kind == SceneKind::kAir ? "air" : "tissue"; }
SceneKind ParseSceneKind(const std::string& text) {
  return ParseName<SceneKind>(text, {{"air", SceneKind::kAir}, {"tissue", SceneKind::kTissue}}, "scene");
}
const char* NeedleKindName(NeedleKind kind) { return kind == NeedleKind::kMetal ? "metal" : "glass"; }
NeedleKind ParseNeedleKind(const std::string& text) {
  return ParseName<NeedleKind>(text, {{"metal", NeedleKind::kMetal}, {"glass", NeedleKind::kGlass}},
                               "needle kind");
}
const char* SpeckleModelName(SpeckleModel model) {
  return model == SpeckleModel::kRayleigh ? "rayleigh" : "gamma";
}
SpeckleModel ParseSpeckleModel(const std::string& text) {
  return ParseName<SpeckleModel>(
      text, {{"rayleigh", SpeckleModel::kRayleigh}, {"gamma", SpeckleModel::kGamma}}, "speckle model");
}
const char* LostBScanFillName(LostBScanFill fill) { return fill == LostBScanFill::kZero ? "zero" : "repeat"; }
LostBScanFill ParseLostBScanFill(const std::string& text) {
  return ParseName<LostBScanFill>(text, {{"zero", LostBScanFill::kZero}, {"repeat", LostBScanFill::kRepeat}},
                                  "lost B-scan fill");
}

std::vector<RetinaLayer> DefaultRetinaLayers() {
  // Thicknesses after Hendrickson & Hicks (porcine) and Spaide & Curcio (human OCT band naming);
  // reflectivities relative to the noise floor, chosen to match the band contrast of real iOCT.
  return {
      {"nerve_fibre_layer", 32.0, 27.0, 2.0, true},
      {"ganglion_cell_layer", 38.0, 16.5, 1.5, true},
      {"inner_plexiform_layer", 34.0, 22.0, 1.5, true},
      {"inner_nuclear_layer", 34.0, 11.0, 1.0, true},
      {"outer_plexiform_layer", 20.0, 19.5, 1.0, true},
      {"outer_nuclear_layer", 58.0, 8.5, 0.8, false},
      {"external_limiting_membrane", 4.0, 17.0, 0.8, false},
      {"myoid_zone", 14.0, 10.0, 0.8, false},
      {"ellipsoid_zone", 9.0, 29.0, 2.0, false},
      {"outer_segments", 16.0, 15.0, 2.0, false},
      {"retinal_pigment_epithelium", 24.0, 35.0, 15.0, false},
  };
}

Eigen::Vector3d NeedleDirection(double theta_z_rad, double theta_y_rad) {
  return {std::cos(theta_y_rad) * std::sin(theta_z_rad), std::cos(theta_y_rad) * std::cos(theta_z_rad),
          std::sin(theta_y_rad)};
}

void SceneParameters::Validate() const {
  try {
    geometry.Validate();
  } catch (const std::invalid_argument& error) {
    throw std::invalid_argument(std::string("SceneParameters: geometry: ") + error.what());
  }
  CheckRange("refractive_index", refractive_index, 1.0, 2.0, "");

  const RetinaParameters& r = retina;
  CheckRange("retina.bruch_depth_um", r.bruch_depth_um, -1e5, 1e5, "um");
  CheckPositive("retina.curvature_radius_um", r.curvature_radius_um, "um");
  CheckRange("retina.tilt_x_rad", r.tilt_x_rad, -0.5, 0.5, "rad");
  CheckRange("retina.tilt_y_rad", r.tilt_y_rad, -0.5, 0.5, "rad");
  CheckRange("retina.thickness_scale", r.thickness_scale, 0.5, 2.0, "");
  CheckRange("retina.undulation_amplitude_um", r.undulation_amplitude_um, 0.0, 100.0, "um");
  CheckPositive("retina.undulation_wavelength_um", r.undulation_wavelength_um, "um");
  CheckRange("retina.undulation_phase_rad", r.undulation_phase_rad, -1e3, 1e3, "rad");
  CheckRange("retina.thickness_variation", r.thickness_variation, 0.0, 0.5, "");
  CheckRange("retina.fovea_x_um", r.fovea_x_um, -1e5, 1e5, "um");
  CheckRange("retina.fovea_y_um", r.fovea_y_um, -1e5, 1e5, "um");
  CheckPositive("retina.fovea_radius_um", r.fovea_radius_um, "um");
  CheckRange("retina.fovea_depth_fraction", r.fovea_depth_fraction, 0.0, 1.0, "");
  if (r.layers.empty() || r.layers.size() > 16) Reject("retina.layers count", r.layers.size(), "1 .. 16");
  for (std::size_t n = 0; n < r.layers.size(); ++n) {
    const std::string prefix = "retina.layers[" + std::to_string(n) + "].";
    CheckRange(prefix + "thickness_um", r.layers[n].thickness_um, 0.1, 1000.0, "um");
    CheckRange(prefix + "reflectivity_db", r.layers[n].reflectivity_db, -60.0, 80.0, "dB");
    CheckRange(prefix + "attenuation_per_mm", r.layers[n].attenuation_per_mm, 0.0, 200.0, "1/mm");
  }
  CheckRange("retina.ilm_reflectivity_db", r.ilm_reflectivity_db, -60.0, 80.0, "dB");
  CheckRange("retina.choroid_thickness_um", r.choroid_thickness_um, 0.0, 2000.0, "um");
  for (auto [name, value] : {std::pair{"choroid_reflectivity_db", r.choroid_reflectivity_db},
                             {"sclera_reflectivity_db", r.sclera_reflectivity_db},
                             {"vessel_reflectivity_db", r.vessel_reflectivity_db},
                             {"choroid_vessel_reflectivity_db", r.choroid_vessel_reflectivity_db}}) {
    CheckRange(std::string("retina.") + name, value, -60.0, 80.0, "dB");
  }
  for (auto [name, value] : {std::pair{"choroid_attenuation_per_mm", r.choroid_attenuation_per_mm},
                             {"sclera_attenuation_per_mm", r.sclera_attenuation_per_mm},
                             {"vessel_attenuation_per_mm", r.vessel_attenuation_per_mm}}) {
    CheckRange(std::string("retina.") + name, value, 0.0, 200.0, "1/mm");
  }
  if (r.vessels.size() > 64) Reject("retina.vessels count", r.vessels.size(), "0 .. 64");
  for (std::size_t n = 0; n < r.vessels.size(); ++n) {
    const std::string prefix = "retina.vessels[" + std::to_string(n) + "].";
    CheckRange(prefix + "x_um", r.vessels[n].x_um, -1e5, 1e5, "um");
    CheckRange(prefix + "y_um", r.vessels[n].y_um, -1e5, 1e5, "um");
    CheckRange(prefix + "direction_rad", r.vessels[n].direction_rad, -1e3, 1e3, "rad");
    CheckRange(prefix + "depth_um", r.vessels[n].depth_um, 0.0, 2000.0, "um");
    CheckRange(prefix + "radius_um", r.vessels[n].radius_um, 1.0, 500.0, "um");
  }

  const VitreousParameters& v = vitreous;
  if (v.present && kind == SceneKind::kAir) {
    throw std::invalid_argument("SceneParameters: vitreous.present = true in an air scene; expected false");
  }
  CheckRange("vitreous.surface_depth_um", v.surface_depth_um, -1e5, 1e5, "um");
  CheckRange("vitreous.surface_tilt_x_rad", v.surface_tilt_x_rad, -0.5, 0.5, "rad");
  CheckRange("vitreous.surface_tilt_y_rad", v.surface_tilt_y_rad, -0.5, 0.5, "rad");
  CheckRange("vitreous.surface_reflectivity_db", v.surface_reflectivity_db, -60.0, 80.0, "dB");
  CheckRange("vitreous.reflectivity_db", v.reflectivity_db, -60.0, 80.0, "dB");
  CheckRange("vitreous.attenuation_per_mm", v.attenuation_per_mm, 0.0, 200.0, "1/mm");

  const NeedleParameters& n = needle;
  for (int axis = 0; axis < 3; ++axis) {
    CheckRange("needle.p_VN_um[" + std::to_string(axis) + "]", n.p_VN_um[axis], -1e5, 1e5, "um");
  }
  CheckRange("needle.theta_z_rad", n.theta_z_rad, -1e3, 1e3, "rad");
  CheckRange("needle.theta_y_rad", n.theta_y_rad, 0.0, std::numbers::pi / 4.0 + 1e-9, "rad (0 .. 45 deg)");
  CheckRange("needle.outer_diameter_um", n.outer_diameter_um, 10.0, 2000.0, "um");
  CheckRange("needle.inner_diameter_um", n.inner_diameter_um, 0.0, n.outer_diameter_um * 0.95,
             "um (below the outer diameter)");
  CheckRange("needle.bevel_angle_rad", n.bevel_angle_rad, 0.1, 1.5, "rad");
  CheckRange("needle.bevel_roll_rad", n.bevel_roll_rad, -1e3, 1e3, "rad");
  CheckPositive("needle.indentation_width_um", n.indentation_width_um, "um");
  CheckRange("needle.surface_reflectivity_db", n.surface_reflectivity_db, -60.0, 80.0, "dB");
  CheckRange("needle.diffuse_fraction", n.diffuse_fraction, 0.0, 1.0, "");
  CheckRange("needle.specular_exponent", n.specular_exponent, 0.0, 100.0, "");
  CheckRange("needle.glass_refractive_index", n.glass_refractive_index, 1.0, 2.5, "");
  CheckRange("needle.glass_wall_reflectivity_db", n.glass_wall_reflectivity_db, -60.0, 80.0, "dB");
  CheckRange("needle.glass_transmission", n.glass_transmission, 0.0, 1.0, "");

  const ImagingParameters& m = imaging;
  if (m.speckle_looks < 1 || m.speckle_looks > 4) Reject("imaging.speckle_looks", m.speckle_looks, "1 .. 4");
  CheckRange("imaging.speckle_grain_x_um", m.speckle_grain_x_um, 0.0, 200.0, "um");
  CheckRange("imaging.speckle_grain_z_um", m.speckle_grain_z_um, 0.0, 200.0, "um");
  CheckRange("imaging.axial_resolution_um", m.axial_resolution_um, 0.0, 50.0, "um");
  CheckPositive("imaging.rolloff_6db_depth_um", m.rolloff_6db_depth_um, "um");
  CheckRange("imaging.focus_depth_um", m.focus_depth_um, -1e5, 1e5, "um");
  CheckPositive("imaging.focus_rayleigh_range_um", m.focus_rayleigh_range_um, "um");
  CheckRange("imaging.zero_delay_depth_um", m.zero_delay_depth_um, -1e5, 1e5, "um");
  CheckRange("imaging.noise_floor_db", m.noise_floor_db, -60.0, 80.0, "dB");
  CheckRange("imaging.display_min_db", m.display_min_db, -100.0, 100.0, "dB");
  CheckRange("imaging.display_max_db", m.display_max_db, m.display_min_db + 1.0, 150.0,
             "dB (at least 1 dB above display_min_db)");
  CheckRange("imaging.mirror_gain_db", m.mirror_gain_db, -100.0, 0.0, "dB");
  CheckRange("imaging.lost_bscan_fraction", m.lost_bscan_fraction, 0.0, 0.9, "");
  CheckRange("imaging.axial_motion_um", m.axial_motion_um, 0.0, 100.0, "um");
}

SceneParameters RandomScene(SceneKind kind, std::uint64_t seed, const host::VolumeGeometry& geometry) {
  Xoshiro256 random(seed, RandomEffect::kScene, 0);
  SceneParameters scene;
  scene.kind = kind;
  scene.seed = seed;
  scene.geometry = geometry;
  const host::VolumeGeometry& g = scene.geometry;
  const double width_um = (g.ascan_count - 1) * g.spacing_x_um;
  const double height_um = (g.bscan_count - 1) * g.spacing_y_um;
  const double depth_um = g.samples_per_ascan * g.spacing_z_um;
  const double n = scene.refractive_index;

  RetinaParameters& retina = scene.retina;
  retina.curvature_radius_um = random.Uniform(9000.0, 16000.0);
  retina.tilt_x_rad = random.Uniform(-0.12, 0.12);
  retina.tilt_y_rad = random.Uniform(-0.12, 0.12);
  retina.thickness_scale = random.Uniform(0.85, 1.12);
  retina.undulation_amplitude_um = random.Uniform(1.0, 7.0);
  retina.undulation_wavelength_um = random.Uniform(400.0, 1200.0);
  retina.undulation_phase_rad = random.Uniform(0.0, 6.283);
  retina.fovea = random.Uniform() < 0.15;
  retina.fovea_x_um = random.Uniform(0.25, 0.75) * width_um;
  retina.fovea_y_um = random.Uniform(0.25, 0.75) * height_um;
  retina.fovea_radius_um = random.Uniform(300.0, 500.0);
  for (RetinaLayer& layer : retina.layers) layer.reflectivity_db += random.Uniform(-1.5, 1.5);
  const int retinal_vessels = static_cast<int>(random.Below(4));
  const int choroidal_vessels = 6 + static_cast<int>(random.Below(10));
  for (int v = 0; v < retinal_vessels + choroidal_vessels; ++v) {
    Vessel vessel;
    vessel.choroidal = v >= retinal_vessels;
    vessel.x_um = random.Uniform(0.0, width_um);
    vessel.y_um = random.Uniform(0.0, height_um);
    vessel.direction_rad = random.Uniform(0.0, 6.283);
    vessel.radius_um = vessel.choroidal ? random.Uniform(12.0, 45.0) : random.Uniform(15.0, 40.0);
    vessel.depth_um = vessel.choroidal ? random.Uniform(vessel.radius_um + 10.0, 180.0)
                                       : random.Uniform(vessel.radius_um + 5.0, vessel.radius_um + 30.0);
    retina.vessels.push_back(vessel);
  }

  // Depth budget (optical): keep the choroid inside the volume and the needle above the top edge.
  NeedleParameters& needle = scene.needle;
  needle.kind = random.Uniform() < 0.8 ? NeedleKind::kMetal : NeedleKind::kGlass;
  if (needle.kind == NeedleKind::kGlass) {
    needle.outer_diameter_um = random.Uniform(80.0, 140.0);
    needle.inner_diameter_um = needle.outer_diameter_um * random.Uniform(0.55, 0.75);
  }
  needle.theta_z_rad = random.Uniform(-std::numbers::pi, std::numbers::pi);
  needle.theta_y_rad = random.Uniform(0.0, std::numbers::pi / 4.0);
  needle.bevel_angle_rad = random.Uniform(0.28, 0.5);
  needle.bevel_roll_rad = random.Uniform(-0.4, 0.4);
  needle.p_VN_um.x() = random.Uniform(0.25, 0.75) * width_um;
  needle.p_VN_um.y() = random.Uniform(0.25, 0.75) * height_um;

  // Geometric depth of the ILM at the tip, before indentation (the same formula as TissueModel without
  // the undulation, which is a few um).
  auto surface_depth_at_tip = [&](double bruch_um) {
    const double dx = needle.p_VN_um.x() - 0.5 * width_um;
    const double dy = needle.p_VN_um.y() - 0.5 * height_um;
    double total = 0.0;
    for (const RetinaLayer& layer : retina.layers) total += layer.thickness_um;
    return bruch_um + std::tan(retina.tilt_x_rad) * dx + std::tan(retina.tilt_y_rad) * dy +
           (dx * dx + dy * dy) / (2.0 * retina.curvature_radius_um) - total * retina.thickness_scale;
  };

  if (kind == SceneKind::kTissue) {
    scene.vitreous.present = true;
    scene.vitreous.surface_depth_um = random.Uniform(120.0, 450.0);
    scene.vitreous.surface_tilt_x_rad = random.Uniform(-0.03, 0.03);
    scene.vitreous.surface_tilt_y_rad = random.Uniform(-0.03, 0.03);
    // Bruch's membrane at optical depth ~ 0.55-0.72 of the volume.
    const double bruch_optical_um = random.Uniform(0.55, 0.72) * depth_um;
    retina.bruch_depth_um =
        scene.vitreous.surface_depth_um + (bruch_optical_um - scene.vitreous.surface_depth_um) / n;
    const double ilm_um = surface_depth_at_tip(retina.bruch_depth_um);
    const double state = random.Uniform();
    if (state < 0.4) {  // above the retina, in the vitreous
      needle.p_VN_um.z() = ilm_um - random.Uniform(30.0, 450.0);
    } else if (state < 0.7) {  // touching: pressing the surface down
      needle.p_VN_um.z() = ilm_um + random.Uniform(5.0, 50.0);
      needle.punctured = false;
    } else {  // inserted, at most to the RPE
      needle.p_VN_um.z() = ilm_um + random.Uniform(20.0, 240.0) * retina.thickness_scale;
      needle.punctured = true;
    }
    needle.p_VN_um.z() = std::max(needle.p_VN_um.z(), scene.vitreous.surface_depth_um + 80.0);
  } else {
    retina.present = random.Uniform() < 0.7;
    retina.bruch_depth_um = random.Uniform(0.5, 0.62) * depth_um;
    const double ilm_optical_um = surface_depth_at_tip(retina.bruch_depth_um);
    const double floor_um = retina.present ? ilm_optical_um - 40.0 : 0.8 * depth_um;
    needle.p_VN_um.z() = random.Uniform(std::min(300.0, floor_um - 50.0), floor_um);
  }
  scene.imaging.focus_depth_um = random.Uniform(0.45, 0.65) * depth_um;
  scene.Validate();
  return scene;
}

}  // namespace ioct::sim
