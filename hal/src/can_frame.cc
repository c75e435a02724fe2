#include "ioct/hal/can_frame.h"

#include <algorithm>

#include "ioct/hal/can_bus.h"

namespace ioct::hal {

bool SameContent(const CanFrame& a, const CanFrame& b) {
  if (a.id != b.id || a.extended != b.extended || a.remote != b.remote || a.error != b.error ||
      a.dlc != b.dlc) {
    return false;
  }
  if (a.remote) return true;
  const int count = std::min<int>(a.dlc, 8);
  return std::equal(a.data.begin(), a.data.begin() + count, b.data.begin());
}

const char* CanBusStateName(CanBusState state) {
  switch (state) {
    case CanBusState::kErrorActive:
      return "error-active";
    case CanBusState::kErrorPassive:
      return "error-passive";
    case CanBusState::kBusOff:
      return "bus-off";
  }
  return "unknown";
}

CanBusState BusStateAfterErrorFrame(const CanFrame& error_frame, CanBusState current) {
  if (!error_frame.error) return current;
  const std::uint32_t classes = error_frame.id;
  if (classes & can_error::kBusOff) return CanBusState::kBusOff;
  if (classes & can_error::kRestarted) return CanBusState::kErrorActive;
  if (classes & can_error::kController) {
    const std::uint8_t detail = error_frame.dlc >= 2 ? error_frame.data[1] : 0;
    if (detail & (can_error::kControllerRxPassive | can_error::kControllerTxPassive)) {
      return CanBusState::kErrorPassive;
    }
    if (detail & can_error::kControllerActive) return CanBusState::kErrorActive;
  }
  return current;
}

bool CanFilter::Matches(const CanFrame& frame) const {
  if (frame.error) return true;
  if (match_extended && frame.extended != extended) return false;
  return (frame.id & mask) == (id & mask);
}

}  // namespace ioct::hal
