#include "ioct/sim/ground_truth_io.h"

#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "ioct/sim/needle_geometry.h"
#include "ioct/sim/scene_json.h"

namespace ioct::sim {
namespace {

using nlohmann::json;

// NaN as JSON null.
json Number(double value) { return std::isfinite(value) ? json(value) : json(nullptr); }

// The six maps in file order; works for const and mutable truth.
template <typename Truth>
auto Maps(Truth& truth) {
  return std::array{&truth.vitreous_surface_k, &truth.ilm_k,          &truth.rpe_top_k, &truth.bruch_k,
                    &truth.needle_top_k,       &truth.needle_bottom_k};
}

}  // namespace

nlohmann::json GroundTruthToJson(const GroundTruth& truth) {
  const host::VolumeGeometry& g = truth.scene.geometry;
  const Eigen::Vector3d d = NeedleDirection(truth.theta_z_rad, truth.theta_y_rad);
  json j;
  j["format"] = "ioct-sim truth v1";
  j["scene_kind"] = SceneKindName(truth.scene.kind);
  j["seed"] = truth.scene.seed;
  j["tip_voxel"] = {truth.tip_voxel.i, truth.tip_voxel.j, truth.tip_voxel.k};
  j["tip_um"] = {{"x_um", truth.p_VN_um.x()},
                 {"y_um", truth.p_VN_um.y()},
                 {"z_geometric_um", truth.p_VN_um.z()},
                 {"z_optical_um", truth.tip_optical_depth_um}};
  j["p_VN_um"] = {truth.p_VN_um.x(), truth.p_VN_um.y(), truth.p_VN_um.z()};
  j["tip_optical_depth_um"] = truth.tip_optical_depth_um;
  j["theta_z_rad"] = truth.theta_z_rad;
  j["theta_y_rad"] = truth.theta_y_rad;
  j["theta_y_optical_rad"] = truth.theta_y_optical_rad;
  j["needle_direction_V"] = {d.x(), d.y(), d.z()};
  j["needle_kind"] = NeedleKindName(truth.scene.needle.kind);
  j["needle_present"] = truth.scene.needle.present;
  j["contact_state"] = truth.contact_state;
  j["indentation_depth_um"] = truth.indentation_depth_um;
  j["lost_bscans"] = truth.lost_bscans;
  j["lost_bscan_fill"] = LostBScanFillName(truth.scene.imaging.lost_bscan_fill);
  j["axial_offset_um"] = truth.axial_offset_um;
  j["spacing_um"] = {g.spacing_x_um, g.spacing_y_um, g.spacing_z_um};
  j["size_voxels"] = {g.ascan_count, g.bscan_count, g.samples_per_ascan};
  j["refractive_index"] = truth.scene.refractive_index;
  j["depth_convention"] =
      "k is optical depth: z_optical_um = k * spacing_um[2]; below the first interface geometric = first + "
      "(optical - first) / refractive_index";
  const int i_tip = std::clamp(static_cast<int>(std::lround(truth.tip_voxel.i)), 0, g.ascan_count - 1);
  const int j_tip = std::clamp(static_cast<int>(std::lround(truth.tip_voxel.j)), 0, g.bscan_count - 1);
  if (!truth.ilm_k.empty()) {
    j["ilm_k_at_tip"] = Number(truth.At(truth.ilm_k, i_tip, j_tip));
    j["rpe_top_k_at_tip"] = Number(truth.At(truth.rpe_top_k, i_tip, j_tip));
    j["bruch_k_at_tip"] = Number(truth.At(truth.bruch_k, i_tip, j_tip));
    std::size_t footprint = 0;
    for (float value : truth.needle_top_k) footprint += std::isnan(value) ? 0 : 1;
    j["needle_footprint_ascans"] = footprint;
  }
  j["needle_mask_file"] = "needle_mask.png";
  j["surfaces_file"] = "surfaces.nrrd";
  j["surfaces_maps"] = json::array();
  for (const char* name : kSurfaceMapNames) j["surfaces_maps"].push_back(name);
  j["surfaces_layout"] =
      "float32 little-endian, sizes X Y 6 (i fastest), optical depth in samples k, NaN = absent";
  j["render_seconds"] = truth.render_seconds;
  j["scene"] = SceneToJson(truth.scene);
  return j;
}

WriteStatus WriteRenderOutput(const std::string& directory, const host::Volume& volume,
                              const GroundTruth& truth, host::NrrdEncoding encoding) {
  std::error_code error;
  std::filesystem::create_directories(directory, error);
  if (error) return {false, directory + ": cannot create: " + error.message()};
  const std::filesystem::path dir(directory);
  const host::VolumeGeometry& g = truth.scene.geometry;

  host::NrrdWriteOptions options;
  options.encoding = encoding;
  options.key_values["ioct_scene"] = SceneKindName(truth.scene.kind);
  options.key_values["ioct_seed"] = std::to_string(truth.scene.seed);
  options.key_values["ioct_depth"] = "optical path length";
  const host::FileStatus nrrd = host::WriteNrrd((dir / "volume.nrrd").string(), volume, options);
  if (!nrrd.ok()) return {false, nrrd.message()};

  {
    std::ofstream out(dir / "truth.json");
    out << GroundTruthToJson(truth).dump(1) << "\n";
    if (!out) return {false, (dir / "truth.json").string() + ": write failed"};
  }
  {
    std::ofstream out(dir / "surfaces.nrrd", std::ios::binary);
    out << "NRRD0004\n# ioct-sim ground truth maps: optical depth in samples k, NaN = absent\n"
        << "type: float\ndimension: 3\nsizes: " << g.ascan_count << " " << g.bscan_count << " 6\n"
        << "kinds: domain domain list\nendian: little\nencoding: raw\n"
        << "labels: \"i\" \"j\" \"map\"\nioct_maps:=";
    for (int n = 0; n < 6; ++n) out << (n ? " " : "") << kSurfaceMapNames[n];
    out << "\n\n";
    for (int n = 0; n < 6; ++n) {
      const std::vector<float>& map = *Maps(truth)[n];
      out.write(reinterpret_cast<const char*>(map.data()),
                static_cast<std::streamsize>(map.size() * sizeof(float)));
    }
    if (!out) return {false, (dir / "surfaces.nrrd").string() + ": write failed"};
  }
  cv::Mat mask(g.bscan_count, g.ascan_count, CV_8U, cv::Scalar(0));
  for (int j = 0; j < g.bscan_count; ++j) {
    for (int i = 0; i < g.ascan_count; ++i) mask.at<std::uint8_t>(j, i) = truth.NeedleAt(i, j) ? 255 : 0;
  }
  if (!cv::imwrite((dir / "needle_mask.png").string(), mask)) {
    return {false, (dir / "needle_mask.png").string() + ": write failed"};
  }
  return {};
}

WriteStatus ReadSurfaceMaps(const std::string& path, GroundTruth* truth) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return {false, path + ": cannot open: " + std::strerror(errno)};
  const host::VolumeGeometry& g = truth->scene.geometry;
  std::string line;
  std::string sizes;
  while (std::getline(in, line) && !line.empty()) {
    if (line.rfind("sizes: ", 0) == 0) sizes = line.substr(7);
  }
  const std::string expected = std::to_string(g.ascan_count) + " " + std::to_string(g.bscan_count) + " 6";
  if (sizes != expected) return {false, path + ": sizes '" + sizes + "', expected '" + expected + "'"};
  const std::size_t count = static_cast<std::size_t>(g.ascan_count) * g.bscan_count;
  for (int n = 0; n < 6; ++n) {
    std::vector<float>& map = *Maps(*truth)[n];
    map.resize(count);
    in.read(reinterpret_cast<char*>(map.data()), static_cast<std::streamsize>(count * sizeof(float)));
  }
  if (!in) return {false, path + ": data shorter than the header says"};
  return {};
}

}  // namespace ioct::sim
