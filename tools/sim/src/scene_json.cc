#include "ioct/sim/scene_json.h"

#include <set>
#include <stdexcept>
#include <string>

namespace ioct::sim {
namespace {

using nlohmann::json;

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw std::invalid_argument("scene JSON: " + path + ": " + what);
}

const char* SampleTypeName(host::SampleType type) {
  return type == host::SampleType::kUint8 ? "uint8" : "uint16";
}

// JSON values of the member types.
json ToJson(double value) { return value; }
json ToJson(int value) { return value; }
json ToJson(bool value) { return value; }
json ToJson(std::uint64_t value) { return value; }
json ToJson(const std::string& value) { return value; }
json ToJson(const Eigen::Vector3d& value) { return json::array({value.x(), value.y(), value.z()}); }
json ToJson(SceneKind value) { return SceneKindName(value); }
json ToJson(NeedleKind value) { return NeedleKindName(value); }
json ToJson(SpeckleModel value) { return SpeckleModelName(value); }
json ToJson(LostBScanFill value) { return LostBScanFillName(value); }
json ToJson(host::SampleType value) { return SampleTypeName(value); }

void FromJson(const json& j, const std::string& path, double* value) {
  if (!j.is_number()) Fail(path, "expected a number, got " + j.dump());
  *value = j.get<double>();
}
void FromJson(const json& j, const std::string& path, int* value) {
  if (!j.is_number_integer()) Fail(path, "expected an integer, got " + j.dump());
  *value = j.get<int>();
}
void FromJson(const json& j, const std::string& path, bool* value) {
  if (!j.is_boolean()) Fail(path, "expected true or false, got " + j.dump());
  *value = j.get<bool>();
}
void FromJson(const json& j, const std::string& path, std::uint64_t* value) {
  if (!j.is_number_unsigned()) Fail(path, "expected an integer >= 0, got " + j.dump());
  *value = j.get<std::uint64_t>();
}
void FromJson(const json& j, const std::string& path, std::string* value) {
  if (!j.is_string()) Fail(path, "expected a string, got " + j.dump());
  *value = j.get<std::string>();
}
void FromJson(const json& j, const std::string& path, Eigen::Vector3d* value) {
  if (!j.is_array() || j.size() != 3 || !j[0].is_number() || !j[1].is_number() || !j[2].is_number()) {
    Fail(path, "expected [x, y, z] numbers, got " + j.dump());
  }
  *value = {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}
template <typename Enum, typename Parse>
void EnumFromJson(const json& j, const std::string& path, Enum* value, Parse parse) {
  if (!j.is_string()) Fail(path, "expected a string, got " + j.dump());
  try {
    *value = parse(j.get<std::string>());
  } catch (const std::invalid_argument& error) {
    Fail(path, error.what());
  }
}
void FromJson(const json& j, const std::string& path, SceneKind* value) {
  EnumFromJson(j, path, value, ParseSceneKind);
}
void FromJson(const json& j, const std::string& path, NeedleKind* value) {
  EnumFromJson(j, path, value, ParseNeedleKind);
}
void FromJson(const json& j, const std::string& path, SpeckleModel* value) {
  EnumFromJson(j, path, value, ParseSpeckleModel);
}
void FromJson(const json& j, const std::string& path, LostBScanFill* value) {
  EnumFromJson(j, path, value, ParseLostBScanFill);
}
void FromJson(const json& j, const std::string& path, host::SampleType* value) {
  EnumFromJson(j, path, value, [](const std::string& text) {
    if (text == "uint8") return host::SampleType::kUint8;
    if (text == "uint16") return host::SampleType::kUint16;
    throw std::invalid_argument("sample type '" + text + "': accepted uint8, uint16");
  });
}

class Writer {
 public:
  template <typename T>
  void operator()(const char* name, const T& value) {
    json_[name] = ToJson(value);
  }
  template <typename Visit>
  void Nested(const char* name, Visit visit) {
    Writer sub;
    visit(sub);
    json_[name] = std::move(sub.json_);
  }
  template <typename T, typename Visit>
  void List(const char* name, const std::vector<T>& list, Visit visit) {
    json array = json::array();
    for (const T& element : list) {
      Writer sub;
      visit(element, sub);
      array.push_back(std::move(sub.json_));
    }
    json_[name] = std::move(array);
  }
  json json_ = json::object();
};

class Reader {
 public:
  Reader(const json& j, std::string path) : json_(j), path_(std::move(path)) {
    if (!j.is_object()) Fail(path_.empty() ? "(top)" : path_, "expected an object, got " + j.dump());
  }
  template <typename T>
  void operator()(const char* name, T& value) {
    if (const json* j = Take(name)) FromJson(*j, path_ + name, &value);
  }
  template <typename Visit>
  void Nested(const char* name, Visit visit) {
    if (const json* j = Take(name)) {
      Reader sub(*j, path_ + name + ".");
      visit(sub);
      sub.Finish();
    }
  }
  template <typename T, typename Visit>
  void List(const char* name, std::vector<T>& list, Visit visit) {
    const json* j = Take(name);
    if (!j) return;
    if (!j->is_array()) Fail(path_ + name, "expected an array, got " + j->dump());
    list.clear();
    for (std::size_t n = 0; n < j->size(); ++n) {
      T element{};
      Reader sub((*j)[n], path_ + name + "[" + std::to_string(n) + "].");
      visit(element, sub);
      sub.Finish();
      list.push_back(std::move(element));
    }
  }
  void Finish() const {
    for (const auto& [key, value] : json_.items()) {
      if (!seen_.count(key)) Fail(path_ + key, "unknown key");
    }
  }

 private:
  const json* Take(const char* name) {
    auto it = json_.find(name);
    if (it == json_.end()) return nullptr;
    seen_.insert(name);
    return &*it;
  }
  const json& json_;
  std::string path_;
  std::set<std::string> seen_;
};

// One description of the fields serves both directions (S is const for writing).
template <typename S, typename V>
void VisitScene(S& s, V& v) {
  v("kind", s.kind);
  v("seed", s.seed);
  v("refractive_index", s.refractive_index);
  v.Nested("geometry", [&](auto& g) {
    g("ascan_count", s.geometry.ascan_count);
    g("bscan_count", s.geometry.bscan_count);
    g("samples_per_ascan", s.geometry.samples_per_ascan);
    g("spacing_x_um", s.geometry.spacing_x_um);
    g("spacing_y_um", s.geometry.spacing_y_um);
    g("spacing_z_um", s.geometry.spacing_z_um);
  });
  v.Nested("retina", [&](auto& r) {
    auto& p = s.retina;
    r("present", p.present);
    r("bruch_depth_um", p.bruch_depth_um);
    r("curvature_radius_um", p.curvature_radius_um);
    r("tilt_x_rad", p.tilt_x_rad);
    r("tilt_y_rad", p.tilt_y_rad);
    r("thickness_scale", p.thickness_scale);
    r("undulation_amplitude_um", p.undulation_amplitude_um);
    r("undulation_wavelength_um", p.undulation_wavelength_um);
    r("undulation_phase_rad", p.undulation_phase_rad);
    r("thickness_variation", p.thickness_variation);
    r("fovea", p.fovea);
    r("fovea_x_um", p.fovea_x_um);
    r("fovea_y_um", p.fovea_y_um);
    r("fovea_radius_um", p.fovea_radius_um);
    r("fovea_depth_fraction", p.fovea_depth_fraction);
    r.List("layers", p.layers, [](auto& layer, auto& l) {
      l("name", layer.name);
      l("thickness_um", layer.thickness_um);
      l("reflectivity_db", layer.reflectivity_db);
      l("attenuation_per_mm", layer.attenuation_per_mm);
      l("thins_at_fovea", layer.thins_at_fovea);
    });
    r("ilm_reflectivity_db", p.ilm_reflectivity_db);
    r("choroid_thickness_um", p.choroid_thickness_um);
    r("choroid_reflectivity_db", p.choroid_reflectivity_db);
    r("choroid_attenuation_per_mm", p.choroid_attenuation_per_mm);
    r("sclera_reflectivity_db", p.sclera_reflectivity_db);
    r("sclera_attenuation_per_mm", p.sclera_attenuation_per_mm);
    r("vessel_reflectivity_db", p.vessel_reflectivity_db);
    r("vessel_attenuation_per_mm", p.vessel_attenuation_per_mm);
    r("choroid_vessel_reflectivity_db", p.choroid_vessel_reflectivity_db);
    r.List("vessels", p.vessels, [](auto& vessel, auto& l) {
      l("x_um", vessel.x_um);
      l("y_um", vessel.y_um);
      l("direction_rad", vessel.direction_rad);
      l("depth_um", vessel.depth_um);
      l("radius_um", vessel.radius_um);
      l("choroidal", vessel.choroidal);
    });
  });
  v.Nested("vitreous", [&](auto& r) {
    auto& p = s.vitreous;
    r("present", p.present);
    r("surface_depth_um", p.surface_depth_um);
    r("surface_tilt_x_rad", p.surface_tilt_x_rad);
    r("surface_tilt_y_rad", p.surface_tilt_y_rad);
    r("surface_reflectivity_db", p.surface_reflectivity_db);
    r("reflectivity_db", p.reflectivity_db);
    r("attenuation_per_mm", p.attenuation_per_mm);
  });
  v.Nested("needle", [&](auto& r) {
    auto& p = s.needle;
    r("present", p.present);
    r("kind", p.kind);
    r("p_VN_um", p.p_VN_um);
    r("theta_z_rad", p.theta_z_rad);
    r("theta_y_rad", p.theta_y_rad);
    r("outer_diameter_um", p.outer_diameter_um);
    r("inner_diameter_um", p.inner_diameter_um);
    r("bevel_angle_rad", p.bevel_angle_rad);
    r("bevel_roll_rad", p.bevel_roll_rad);
    r("punctured", p.punctured);
    r("indentation_width_um", p.indentation_width_um);
    r("surface_reflectivity_db", p.surface_reflectivity_db);
    r("diffuse_fraction", p.diffuse_fraction);
    r("specular_exponent", p.specular_exponent);
    r("glass_refractive_index", p.glass_refractive_index);
    r("glass_wall_reflectivity_db", p.glass_wall_reflectivity_db);
    r("glass_transmission", p.glass_transmission);
  });
  v.Nested("imaging", [&](auto& r) {
    auto& p = s.imaging;
    r("sample_type", p.sample_type);
    r("speckle_model", p.speckle_model);
    r("speckle_looks", p.speckle_looks);
    r("speckle_grain_x_um", p.speckle_grain_x_um);
    r("speckle_grain_z_um", p.speckle_grain_z_um);
    r("axial_resolution_um", p.axial_resolution_um);
    r("rolloff_6db_depth_um", p.rolloff_6db_depth_um);
    r("focus_depth_um", p.focus_depth_um);
    r("focus_rayleigh_range_um", p.focus_rayleigh_range_um);
    r("zero_delay_depth_um", p.zero_delay_depth_um);
    r("noise_floor_db", p.noise_floor_db);
    r("display_min_db", p.display_min_db);
    r("display_max_db", p.display_max_db);
    r("mirror_artifact", p.mirror_artifact);
    r("mirror_gain_db", p.mirror_gain_db);
    r("lost_bscan_fraction", p.lost_bscan_fraction);
    r("lost_bscan_fill", p.lost_bscan_fill);
    r("axial_motion_um", p.axial_motion_um);
  });
}

}  // namespace

nlohmann::json SceneToJson(const SceneParameters& scene) {
  Writer writer;
  VisitScene(scene, writer);
  return std::move(writer.json_);
}

void ApplySceneJson(const nlohmann::json& overrides, SceneParameters* scene) {
  SceneParameters result = *scene;
  Reader reader(overrides, "");
  VisitScene(result, reader);
  reader.Finish();
  result.Validate();
  *scene = std::move(result);
}

}  // namespace ioct::sim
