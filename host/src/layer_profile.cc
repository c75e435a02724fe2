#include "ioct/host/layer_profile.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace ioct::host {

void LayerProfile::Validate() const {
  if (!origin_V_um.allFinite()) {
    throw std::invalid_argument("LayerProfile::Validate: origin_V_um is not finite; expected finite um");
  }
  if (!direction_V.allFinite() || std::abs(direction_V.norm() - 1.0) > 1e-6) {
    throw std::invalid_argument("LayerProfile::Validate: direction_V has norm " +
                                std::to_string(direction_V.norm()) + "; expected a unit vector");
  }
  if (!std::isfinite(column_spacing_um) || column_spacing_um <= 0.0) {
    throw std::invalid_argument("LayerProfile::Validate: column_spacing_um = " +
                                std::to_string(column_spacing_um) + "; expected a finite value > 0");
  }
  if (ilm_depth_um.size() != rpe_depth_um.size()) {
    throw std::invalid_argument("LayerProfile::Validate: ilm_depth_um has " +
                                std::to_string(ilm_depth_um.size()) + " columns, rpe_depth_um " +
                                std::to_string(rpe_depth_um.size()) + "; expected the same count");
  }
  auto check_size = [&](const char* name, std::size_t size) {
    if (size != 0 && size != ilm_depth_um.size()) {
      throw std::invalid_argument(std::string("LayerProfile::Validate: ") + name + " has " + std::to_string(size) +
                                  " entries for " + std::to_string(ilm_depth_um.size()) +
                                  " columns; expected none or one per column");
    }
  };
  check_size("ilm_confidence", ilm_confidence.size());
  check_size("rpe_confidence", rpe_confidence.size());
  check_size("ilm_interpolated", ilm_interpolated.size());
  check_size("rpe_interpolated", rpe_interpolated.size());
  for (const auto* confidences : {&ilm_confidence, &rpe_confidence}) {
    for (const float value : *confidences) {
      if (!(value >= 0.0f && value <= 1.0f)) {
        throw std::invalid_argument("LayerProfile::Validate: a confidence is " + std::to_string(value) +
                                    "; expected [0, 1]");
      }
    }
  }
}

double LayerProfile::ColumnOf(const Eigen::Vector2d& p_V_um) const {
  return (p_V_um - origin_V_um).dot(direction_V) / column_spacing_um;
}

double LayerProfile::DistanceFromLine(const Eigen::Vector2d& p_V_um) const {
  const Eigen::Vector2d offset = p_V_um - origin_V_um;
  return std::abs(offset.x() * direction_V.y() - offset.y() * direction_V.x());
}

std::optional<LayerDepths> LayerProfile::DepthsAtColumn(double column) const {
  const std::size_t count = column_count();
  if (count == 0 || !std::isfinite(column) || column < 0.0 || column > static_cast<double>(count - 1)) {
    return std::nullopt;
  }
  const auto lower = static_cast<std::size_t>(std::floor(column));
  const std::size_t upper = std::min(lower + 1, count - 1);
  const double w = column - static_cast<double>(lower);
  const double ilm = (1.0 - w) * ilm_depth_um[lower] + w * ilm_depth_um[upper];
  const double rpe = (1.0 - w) * rpe_depth_um[lower] + w * rpe_depth_um[upper];
  if (!std::isfinite(ilm) || !std::isfinite(rpe)) return std::nullopt;
  return LayerDepths{ilm, rpe};
}

double LayerProfile::FoundFraction(double column, double half_width_columns, double min_confidence) const {
  const auto count = static_cast<long>(column_count());
  const long first = std::max(0L, static_cast<long>(std::ceil(column - half_width_columns)));
  const long last = std::min(count - 1, static_cast<long>(std::floor(column + half_width_columns)));
  if (last < first) return 0.0;
  long found = 0;
  for (long c = first; c <= last; ++c) {
    const auto index = static_cast<std::size_t>(c);
    if (std::isfinite(ilm_depth_um[index]) && std::isfinite(rpe_depth_um[index]) &&
        IlmConfidence(index) >= min_confidence && RpeConfidence(index) >= min_confidence) {
      ++found;
    }
  }
  return static_cast<double>(found) / static_cast<double>(last - first + 1);
}

LayerMap::LayerMap(double max_line_distance_um) : max_line_distance_um_(max_line_distance_um) {
  if (!std::isfinite(max_line_distance_um) || max_line_distance_um <= 0.0) {
    throw std::invalid_argument("LayerMap: max_line_distance_um = " + std::to_string(max_line_distance_um) +
                                "; expected a finite value > 0");
  }
}

void LayerMap::Add(LayerProfile profile) {
  profile.Validate();
  profiles_.push_back(std::move(profile));
}

std::optional<LayerDepths> LayerMap::DepthsAt(const Eigen::Vector2d& p_V_um) const {
  std::optional<LayerDepths> best;
  double best_distance = std::numeric_limits<double>::infinity();
  for (const LayerProfile& profile : profiles_) {
    const double distance = profile.DistanceFromLine(p_V_um);
    if (distance > max_line_distance_um_ || distance >= best_distance) continue;
    const auto depths = profile.DepthsAtColumn(profile.ColumnOf(p_V_um));
    if (!depths) continue;
    best = depths;
    best_distance = distance;
  }
  return best;
}

int DropLayerSamplesOnNeedle(const Eigen::Vector3d& tip_V_um, const Eigen::Vector3d& direction_V,
                             double band_um, LayerProfile* profile, double below_band_um) {
  if (below_band_um < 0.0) below_band_um = band_um;
  constexpr double kBeyondTipUm = 30.0;
  const Eigen::Vector2d lateral = direction_V.head<2>();
  const double lateral_norm = lateral.norm();
  if (lateral_norm < 1e-9) return 0;  // a vertical needle has no shaft along any lateral line
  const Eigen::Vector2d along = lateral / lateral_norm;
  const double slope = direction_V.z() / lateral_norm;  // depth per um of lateral travel
  int dropped = 0;
  for (std::size_t c = 0; c < profile->column_count(); ++c) {
    const Eigen::Vector2d offset = profile->LateralPointOf(static_cast<double>(c)) - tip_V_um.head<2>();
    const double ahead_um = offset.dot(along);
    if (ahead_um > kBeyondTipUm) continue;
    if ((offset - ahead_um * along).norm() > band_um) continue;
    const double axis_z = tip_V_um.z() + ahead_um * slope;
    for (double* depth : {&profile->ilm_depth_um[c], &profile->rpe_depth_um[c]}) {
      // Depth grows downwards: above the axis the band, below it below_band_um.
      if (std::isfinite(*depth) && *depth - axis_z < below_band_um && axis_z - *depth < band_um) {
        *depth = std::numeric_limits<double>::quiet_NaN();
        ++dropped;
      }
    }
  }
  return dropped;
}

}  // namespace ioct::host
