#pragma once
/// @file JointScaling: the map between a drive's position counts (0x6064 / 0x607A, encoder units) and
/// the joint position in micrometres: position_um = zero_um + counts / counts_per_um. Not rigid and not a
/// frame change: a scale and offset per joint (Q space).

#include <cstdint>

namespace ioct::drivers {

struct JointScaling {
  /// Encoder counts per micrometre; negative reverses the direction. |value| in 1e-6..1e6.
  double counts_per_um = 1.0;
  /// Joint position in um at zero counts.
  double zero_um = 0.0;

  /// Throws std::invalid_argument naming the value and the accepted range.
  void Validate() const;
  /// Counts for `position_um`, rounded to the nearest count. False (and `counts` untouched) when the
  /// position is not finite or the counts fall outside int32.
  bool ToCounts(double position_um, std::int32_t& counts) const;
  double ToUm(std::int32_t counts) const { return zero_um + static_cast<double>(counts) / counts_per_um; }
  /// A speed or acceleration in um/s (or um/s^2) as counts per second (or s^2), |.|, rounded; saturates
  /// at UINT32_MAX. Precondition: finite.
  std::uint32_t RateToCounts(double rate_um) const;
};

}  // namespace ioct::drivers
