#include "ioct/host/service/navigation_options.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace ioct::host::service {

void NavigationOptions::Validate() const {
  planner.Validate();
  safety.Validate();
  correction.Validate();
  if (max_corrections < 0 || max_corrections > 10) {
    throw std::invalid_argument("NavigationOptions::max_corrections = " + std::to_string(max_corrections) +
                                "; expected 0..10");
  }
  if (pose_retries < 0) {
    throw std::invalid_argument("NavigationOptions::pose_retries = " + std::to_string(pose_retries) +
                                "; expected >= 0");
  }
  if (volumes_at_rest < 1 || volumes_at_rest > 9) {
    throw std::invalid_argument("NavigationOptions::volumes_at_rest = " + std::to_string(volumes_at_rest) +
                                "; expected 1..9");
  }
  if (!std::isfinite(robot_motion_sigma_um) || robot_motion_sigma_um < 0.0) {
    throw std::invalid_argument("NavigationOptions::robot_motion_sigma_um = " +
                                std::to_string(robot_motion_sigma_um) + "; expected a finite value >= 0 um");
  }
  if (!tip_offset_N_um.allFinite()) {
    throw std::invalid_argument("NavigationOptions::tip_offset_N_um is not finite; expected finite um");
  }
}

}  // namespace ioct::host::service
