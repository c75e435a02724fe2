#pragma once
/// @file Conversions from the cyclic path's plain values to the wire messages the host receives
/// (ioct.v1.ControllerState, ioct.v1.Reject). Allocate: communication thread only.

#include <string>

#include "ioct/firmware/controller_channels.h"
#include "ioct/firmware/controller_config.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::firmware {

/// Fills `out` from `snapshot`; fault messages name values and limits (e.g. following error in um).
void ToControllerState(const StateSnapshot& snapshot, const ControllerConfig& config,
                       ioct::v1::ControllerState* out);

/// The operator text of one fault, e.g. "joint on node 2: following error 120.5 um exceeds the limit of
/// 100 um".
std::string FaultMessage(const FaultRecord& fault);

/// The Reject for a kPlanRejected event: BUSY, FAULT or OUT_OF_LIMITS with a message naming the values.
ioct::v1::Reject ToReject(const ControllerEvent& event);

/// The answer to the operator's fault reset: an Ack (ACKED_COMMAND_FAULT_RESET) for kFaultResetDone, a
/// Reject (FAULT, naming the persisting cause) for kFaultResetRefused; both carry the reset's challenge.
ioct::v1::ControllerToHost FaultResetAnswer(const ControllerEvent& event);

/// One log line for an event, e.g. "plan 7 completed".
std::string DescribeEvent(const ControllerEvent& event);

ioct::v1::OperatingState ToProtoOperatingState(OperatingState state);

}  // namespace ioct::firmware
