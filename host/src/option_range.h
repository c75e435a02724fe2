#pragma once
// The range check of the options' Validate() (plan_safety.cc, trajectory_planner.cc, layer_surfaces.cc).
// Private to host/src.

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace ioct::host::options_internal {

/// Throws std::invalid_argument "WHERE: NAME = VALUE; expected [LOW, HIGH]" (or "(LOW, HIGH]" with
/// low_open) unless `value` is finite and in that range.
inline void CheckOptionRange(const char* where, const char* name, double value, double low, double high,
                             bool low_open) {
  const bool ok = std::isfinite(value) && (low_open ? value > low : value >= low) && value <= high;
  if (!ok) {
    std::ostringstream out;
    out << where << ": " << name << " = " << value << "; expected " << (low_open ? "(" : "[") << low << ", "
        << high << "]";
    throw std::invalid_argument(out.str());
  }
}

}  // namespace ioct::host::options_internal
