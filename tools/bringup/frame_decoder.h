#pragma once
// Human-readable CANopen decoding of one frame for ioct-can-monitor: NMT, SYNC, EMCY, PDOs (the CSP
// mapping of docs/can.md), SDO requests and responses with abort texts, heartbeats, error frames.
#include <string>

#include "ioct/hal/can_frame.h"

namespace ioct::tools {

/// "TPDO1 node 2: statusword 0x0637 (operation-enabled) position 12345", "SDO-response node 3: abort
/// 0x2000:00 0x06020000 object does not exist in the object dictionary", ...
std::string DescribeCanopenFrame(const hal::CanFrame& frame);
/// "181  [6] 37 06 39 30 00 00"
std::string RawFrame(const hal::CanFrame& frame);

}  // namespace ioct::tools
