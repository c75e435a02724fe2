#include "ioct/firmware/motion_types.h"

namespace ioct::firmware {

const char* PhaseName(Phase phase) {
  switch (phase) {
    case Phase::kFreeSpace:
      return "FREE_SPACE";
    case Phase::kApproach:
      return "APPROACH";
    case Phase::kInsertion:
      return "INSERTION";
    case Phase::kRetract:
      return "RETRACT";
    case Phase::kHold:
      return "HOLD";
  }
  return "UNKNOWN";
}

}  // namespace ioct::firmware
