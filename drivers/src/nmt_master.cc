#include "ioct/drivers/nmt_master.h"

namespace ioct::drivers {

DriverStatus NmtMaster::Send(NmtCommand command, std::uint8_t node_id) {
  if (node_id > kMaxNodeId) {
    return DriverStatus::Format(DriverCode::kInvalidArgument, "NMT %s: node id %u outside 0..127 (0 = all)",
                                NmtCommandName(command), node_id);
  }
  const hal::HalStatus status = bus_.Send(MakeNmtFrame(command, node_id));
  if (!status.ok()) return DriverStatus::FromHal(status, "NMT send");
  return DriverStatus::Ok();
}

}  // namespace ioct::drivers
