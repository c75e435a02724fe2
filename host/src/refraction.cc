#include "ioct/host/refraction.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "ioct/proto/check.h"

namespace ioct::host {

void RefractionOptions::Validate() const {
  auto check = [](const char* name, double value) {
    if (!std::isfinite(value) || value < 1.0 || value > 3.0) {
      throw std::invalid_argument("RefractionOptions::Validate: " + std::string(name) + " = " +
                                  std::to_string(value) + "; expected a refractive index in [1, 3]");
    }
  };
  check("index_above_ilm", index_above_ilm);
  check("index_tissue", index_tissue);
}

double GeometricDepthFromOptical(double z_V_um, std::optional<double> ilm_depth_um,
                                 const RefractionOptions& options) {
  if (!ilm_depth_um || z_V_um <= *ilm_depth_um) return z_V_um / options.index_above_ilm;
  return *ilm_depth_um / options.index_above_ilm + (z_V_um - *ilm_depth_um) / options.index_tissue;
}

double OpticalDepthFromGeometric(double z_G_um, std::optional<double> ilm_depth_um,
                                 const RefractionOptions& options) {
  if (!ilm_depth_um) return z_G_um * options.index_above_ilm;
  const double ilm_G_um = *ilm_depth_um / options.index_above_ilm;
  if (z_G_um <= ilm_G_um) return z_G_um * options.index_above_ilm;
  return *ilm_depth_um + (z_G_um - ilm_G_um) * options.index_tissue;
}

RefractionCorrection::RefractionCorrection(const LayerMap& layers, const RefractionOptions& options)
    : layers_(layers), options_(options) {
  options_.Validate();
}

std::optional<double> RefractionCorrection::IlmDepthAt(const Eigen::Vector2d& p_V_um) const {
  const auto depths = layers_.DepthsAt(p_V_um);
  if (!depths) return std::nullopt;
  return depths->ilm_depth_um;
}

Eigen::Vector3d RefractionCorrection::GeometricFromOptical(const Eigen::Vector3d& p_V) const {
  const auto ilm = IlmDepthAt(p_V.head<2>());
  return {p_V.x(), p_V.y(), GeometricDepthFromOptical(p_V.z(), ilm, options_)};
}

Eigen::Vector3d RefractionCorrection::OpticalFromGeometric(const Eigen::Vector3d& p_G) const {
  const auto ilm = IlmDepthAt(p_G.head<2>());
  return {p_G.x(), p_G.y(), OpticalDepthFromGeometric(p_G.z(), ilm, options_)};
}

Eigen::Vector3d RefractionCorrection::GeometricDirection(const Eigen::Vector3d& p_V,
                                                         const Eigen::Vector3d& direction_V) const {
  IOCT_CHECK(direction_V.norm() > 0.0, std::string("GeometricDirection: zero direction"));
  const auto ilm = IlmDepthAt(p_V.head<2>());
  const bool in_tissue = ilm && p_V.z() > *ilm;
  const double index = in_tissue ? options_.index_tissue : options_.index_above_ilm;
  const Eigen::Vector3d scaled(direction_V.x(), direction_V.y(), direction_V.z() / index);
  return scaled.normalized();
}

}  // namespace ioct::host
