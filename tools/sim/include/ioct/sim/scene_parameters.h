#pragma once
/// @file Everything the iOCT simulator renders from: scan geometry, eye (vitreous, retina layer stack,
/// vessels, choroid), needle (metal 36 G or glass micropipette) and image formation.
///
/// Frames and units: V = volume/scanner frame (host/volume.h), micrometres, origin at the centre of
/// voxel (0, 0, 0), x along the A-scans of a B-scan, y across B-scans, z down the A-scan into the eye.
/// All scene geometry here is GEOMETRIC depth (what a ruler or the robot measures). The rendered volume
/// is in optical depth: above the first interface (vitreous surface, else the ILM) optical = geometric;
/// below it optical = first + n * (geometric - first), n = refractive_index (1.38) for vitreous and
/// tissue. Angles in radians. Needle direction d = (cos(theta_y) sin(theta_z), cos(theta_y) cos(theta_z),
/// sin(theta_y)): theta_z from +Y towards +X in the XY plane, theta_y = pitch below the horizontal
/// (positive = tip deeper). The shaft runs from the tip p_VN backwards along -d out of the volume.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "ioct/host/volume.h"

namespace ioct::sim {

/// The two scene kinds of issue 3.
enum class SceneKind {
  kAir,     ///< needle in air: above a bare retina (no vitreous) or with no tissue at all
  kTissue,  ///< open-sky eye with vitreous: needle above, touching, or inserted into the retina
};
/// "air" / "tissue".
const char* SceneKindName(SceneKind kind);
/// Parses "air" / "tissue"; throws std::invalid_argument naming the accepted values.
SceneKind ParseSceneKind(const std::string& text);

/// One retinal layer, from the ILM downwards. Reflectivity in dB above the noise floor (backscatter
/// per um, before attenuation and gains); attenuation is the intensity attenuation coefficient.
struct RetinaLayer {
  std::string name;
  double thickness_um = 10.0;       ///< geometric, at the reference location; > 0
  double reflectivity_db = 10.0;    ///< finite
  double attenuation_per_mm = 2.0;  ///< >= 0 (intensity, one way; the round trip doubles it)
  bool thins_at_fovea = false;      ///< inner layers that the foveal pit displaces
};

/// Porcine/human retina from ILM to Bruch's membrane, ~270 um: NFL, GCL, IPL, INL, OPL, ONL, ELM,
/// myoid zone, ellipsoid zone, outer segments (interdigitation), RPE (bright, ~25 um).
std::vector<RetinaLayer> DefaultRetinaLayers();

/// A blood vessel: a horizontal cylinder whose axis runs through (x_um, y_um) with direction angle
/// direction_rad in XY (same convention as theta_z), centred depth_um below the ILM (retinal) or below
/// Bruch's membrane (choroidal).
struct Vessel {
  double x_um = 0.0;
  double y_um = 0.0;
  double direction_rad = 0.0;
  double depth_um = 40.0;   ///< geometric, below the ILM or Bruch's membrane; >= 0
  double radius_um = 30.0;  ///< > 0
  bool choroidal = false;   ///< true: dark lumen in the choroid; false: retinal vessel casting a shadow
};

/// The retina and what lies below it.
struct RetinaParameters {
  bool present = true;
  /// Geometric depth of Bruch's membrane (bottom of the RPE) at the volume's XY centre.
  double bruch_depth_um = 1550.0;
  /// Radius of the spherical eye wall; the surface sags by r^2 / (2 R) away from the centre. > 0.
  double curvature_radius_um = 12000.0;
  double tilt_x_rad = 0.0;  ///< surface slope along x (dz/dx = tan), |.| < 0.5
  double tilt_y_rad = 0.0;  ///< surface slope along y
  /// Scales every layer thickness (porcine/human variation), 0.5 .. 2.
  double thickness_scale = 1.0;
  /// Smooth random undulation of the surface (sum of two sinusoids), amplitude and wavelength.
  double undulation_amplitude_um = 4.0;
  double undulation_wavelength_um = 700.0;
  double undulation_phase_rad = 0.0;
  /// Relative thickness variation of the layers across the field (0 .. 0.5).
  double thickness_variation = 0.08;
  bool fovea = false;  ///< optional foveal pit (human; pigs have a visual streak instead)
  double fovea_x_um = 1250.0;
  double fovea_y_um = 1250.0;
  double fovea_radius_um = 400.0;      ///< Gaussian sigma of the pit, > 0
  double fovea_depth_fraction = 0.85;  ///< fraction of the inner layers removed at the centre, 0 .. 1
  std::vector<RetinaLayer> layers = DefaultRetinaLayers();
  double ilm_reflectivity_db = 26.0;  ///< thin ILM reflection (index step at the inner surface)
  double choroid_thickness_um = 220.0;
  double choroid_reflectivity_db = 24.0;
  double choroid_attenuation_per_mm = 9.0;
  double sclera_reflectivity_db = 18.0;
  double sclera_attenuation_per_mm = 6.0;
  double vessel_reflectivity_db = 27.0;  ///< retinal blood: bright, strongly attenuating
  double vessel_attenuation_per_mm = 16.0;
  double choroid_vessel_reflectivity_db = 8.0;  ///< choroidal lumens appear dark
  std::vector<Vessel> vessels;
};

/// The vitreous of the open-sky eye (tissue scene only).
struct VitreousParameters {
  bool present = false;
  double surface_depth_um = 300.0;  ///< geometric depth of the air/vitreous surface at the XY centre
  double surface_tilt_x_rad = 0.0;
  double surface_tilt_y_rad = 0.0;
  double surface_reflectivity_db = 20.0;  ///< specular fluid surface
  double reflectivity_db = 2.5;           ///< weakly scattering gel
  double attenuation_per_mm = 0.3;
};

/// Needle materials.
enum class NeedleKind {
  kMetal,  ///< 36 G bevelled steel needle: opaque, bright top reflection, full shadow below
  kGlass,  ///< glass micropipette: partly transparent walls, lumen, weaker shadow
};
const char* NeedleKindName(NeedleKind kind);
NeedleKind ParseNeedleKind(const std::string& text);

/// The needle: pose explicit so a closed loop (robot) can set it.
struct NeedleParameters {
  bool present = true;
  NeedleKind kind = NeedleKind::kMetal;
  Eigen::Vector3d p_VN_um{1250.0, 1250.0, 900.0};  ///< tip in V, geometric depth
  double theta_z_rad = 0.0;                        ///< yaw, from +Y towards +X, any value
  double theta_y_rad = 0.3;                        ///< pitch below the horizontal, 0 .. pi/4
  double outer_diameter_um = 110.0;                ///< 36 G
  double inner_diameter_um = 60.0;                 ///< lumen; < outer
  double bevel_angle_rad = 0.35;                   ///< angle between the bevel face and the axis, 0.1 .. 1.5
  double bevel_roll_rad = 0.0;                     ///< rotation of the bevel about the axis; 0 = bevel up
  /// When the tip is below the undeformed ILM: false = the retina indents around the tip (touching);
  /// true = the tip punctured it and the tissue closes around the shaft (inserted).
  bool punctured = false;
  double indentation_width_um = 180.0;    ///< Gaussian sigma of the dimple around the tip, > 0
  double surface_reflectivity_db = 50.0;  ///< top-surface reflection at normal incidence
  double diffuse_fraction = 0.15;         ///< share of the reflection independent of incidence, 0 .. 1
  double specular_exponent = 6.0;         ///< falloff of the reflection with cos(incidence), >= 0
  double glass_refractive_index = 1.47;
  double glass_wall_reflectivity_db = 16.0;
  double glass_transmission = 0.55;  ///< intensity transmitted per glass wall, 0 .. 1
};

/// Speckle statistics.
enum class SpeckleModel {
  kRayleigh,  ///< fully developed speckle: exponential intensity (Rayleigh amplitude)
  kGamma,     ///< compounded speckle: gamma intensity with integer shape speckle_looks
};
const char* SpeckleModelName(SpeckleModel model);
SpeckleModel ParseSpeckleModel(const std::string& text);

/// What happens to a lost B-scan in the volume.
enum class LostBScanFill { kZero, kRepeat };
const char* LostBScanFillName(LostBScanFill fill);
LostBScanFill ParseLostBScanFill(const std::string& text);

/// Image formation of the spectral-domain iOCT.
struct ImagingParameters {
  host::SampleType sample_type = host::SampleType::kUint8;
  SpeckleModel speckle_model = SpeckleModel::kRayleigh;
  int speckle_looks = 2;                   ///< gamma shape (kGamma only), 1 .. 4
  double speckle_grain_x_um = 10.0;        ///< lateral correlation length of the speckle, >= 0
  double speckle_grain_z_um = 5.0;         ///< axial correlation length (optical), >= 0
  double axial_resolution_um = 7.0;        ///< FWHM of the axial PSF (optical), >= 0
  double rolloff_6db_depth_um = 2600.0;    ///< optical depth from zero delay where sensitivity drops 6 dB
  double focus_depth_um = 1700.0;          ///< optical depth of the focus
  double focus_rayleigh_range_um = 900.0;  ///< confocal gain 1 / (1 + ((z - zf) / zR)^2), > 0
  double zero_delay_depth_um = 0.0;        ///< optical depth of zero delay (roll-off and mirror reference)
  double noise_floor_db = 0.0;             ///< mean noise intensity, the dB reference of reflectivities
  double display_min_db = 0.0;             ///< maps to 0
  double display_max_db = 36.0;            ///< maps to the type's maximum; > display_min_db
  bool mirror_artifact = false;            ///< complex-conjugate image folded about zero delay
  double mirror_gain_db = -12.0;
  double lost_bscan_fraction = 0.0;  ///< fraction of B-scans lost, 0 .. 0.9
  LostBScanFill lost_bscan_fill = LostBScanFill::kZero;
  double axial_motion_um = 0.0;  ///< step std of a random walk of the tissue between B-scans, >= 0
};

/// A complete scene. Aggregate with in-class defaults; Validate() throws std::invalid_argument.
struct SceneParameters {
  SceneKind kind = SceneKind::kTissue;
  std::uint64_t seed = 1;           ///< seeds every random stream of the rendering
  host::VolumeGeometry geometry{};  ///< default 1000 x 100 x 1024, 2.5 x 25 x 3.3 um
  double refractive_index = 1.38;   ///< vitreous and tissue; 1 .. 2
  RetinaParameters retina{};
  VitreousParameters vitreous{};
  NeedleParameters needle{};
  ImagingParameters imaging{};

  /// Throws std::invalid_argument "SceneParameters: <field> = <value>; expected <range>".
  void Validate() const;
};

/// A plausible scene of `kind` drawn from `seed` (stream RandomEffect::kScene): retina curvature and
/// tilt, layer thickness, vessels, vitreous level, needle kind (mostly metal), pose (yaw any, pitch
/// 0-45 deg) and contact state (tissue: above, touching or inserted), laid out in `geometry` (default:
/// the paper's 1000 x 100 x 1024 scan). Deterministic for a seed. Throws on an invalid geometry.
SceneParameters RandomScene(SceneKind kind, std::uint64_t seed, const host::VolumeGeometry& geometry = {});

/// The needle axis direction d in V for the given angles (unit vector).
Eigen::Vector3d NeedleDirection(double theta_z_rad, double theta_y_rad);

}  // namespace ioct::sim
