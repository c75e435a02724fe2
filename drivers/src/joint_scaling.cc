#include "ioct/drivers/joint_scaling.h"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace ioct::drivers {

void JointScaling::Validate() const {
  const double magnitude = std::abs(counts_per_um);
  if (!std::isfinite(counts_per_um) || magnitude < 1e-6 || magnitude > 1e6) {
    throw std::invalid_argument("JointScaling: counts_per_um " + std::to_string(counts_per_um) +
                                " must be finite with |value| in 1e-6..1e6");
  }
  if (!std::isfinite(zero_um)) throw std::invalid_argument("JointScaling: zero_um must be finite");
}

bool JointScaling::ToCounts(double position_um, std::int32_t& counts) const {
  if (!std::isfinite(position_um)) return false;
  const double value = std::round((position_um - zero_um) * counts_per_um);
  if (!(value >= std::numeric_limits<std::int32_t>::min() &&
        value <= std::numeric_limits<std::int32_t>::max())) {
    return false;
  }
  counts = static_cast<std::int32_t>(value);
  return true;
}

std::uint32_t JointScaling::RateToCounts(double rate_um) const {
  const double value = std::round(std::abs(rate_um * counts_per_um));
  if (!(value < static_cast<double>(std::numeric_limits<std::uint32_t>::max()))) {
    return std::numeric_limits<std::uint32_t>::max();
  }
  return static_cast<std::uint32_t>(value);
}

}  // namespace ioct::drivers
