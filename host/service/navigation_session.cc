#include "ioct/host/service/navigation_session.h"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <utility>
#include <vector>

#include "ioct/host/pose_fusion.h"

namespace ioct::host::service {

namespace {

using Clock = std::chrono::steady_clock;
using ioct::host::NeedlePose;

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

}  // namespace

NavigationSession::NavigationSession(std::unique_ptr<ioct::host::NeedlePoseEstimator> estimator,
                                     std::unique_ptr<ioct::host::LayerProbe> probe,
                                     const NavigationOptions& options)
    : estimator_(std::move(estimator)), probe_(std::move(probe)), options_(options) {
  if (!estimator_ || !probe_) {
    throw std::invalid_argument("NavigationSession: a pose estimator and a layer probe are required; got " +
                                std::string(estimator_ ? "no layer probe" : "no pose estimator"));
  }
  options_.Validate();
}

void NavigationSession::set_tip_offset_N_um(const Eigen::Vector3d& offset) {
  if (!offset.allFinite()) {
    throw std::invalid_argument(
        "NavigationSession::set_tip_offset_N_um: offset is not finite; expected finite um");
  }
  options_.tip_offset_N_um = offset;
}

bool NavigationSession::AcquireVolume(MicroscopeSource& microscope, NavigationTiming* timing,
                                      std::string* why) {
  const auto start = Clock::now();
  const bool acquired = microscope.Acquire(&volume_, &projection_, why);
  timing->acquire_ms += MsSince(start);
  return acquired;
}

void NavigationSession::EstimatePose(NeedlePose* pose) {
  estimator_->Estimate(volume_, projection_.image().empty() ? nullptr : &projection_, pose);
  if (pose->ok()) pose->p_VN_um += pose->R_VN * options_.tip_offset_N_um;
}

bool NavigationSession::AcquireAndEstimate(MicroscopeSource& microscope, NeedlePose* pose,
                                           NavigationTiming* timing) {
  std::string why;
  if (!AcquireVolume(microscope, timing, &why)) {
    pose->code = ioct::host::PoseCode::kNeedleNotFound;
    pose->message = "no volume: " + why;
    return false;
  }
  EstimatePose(pose);
  return pose->ok();
}

bool NavigationSession::AcquireAndEstimateAtRest(MicroscopeSource& microscope, int volumes, NeedlePose* pose,
                                                 NavigationTiming* timing) {
  std::vector<NeedlePose> estimates(static_cast<std::size_t>(std::max(volumes, 1)));
  for (NeedlePose& estimate : estimates) {
    const bool ok = AcquireAndEstimate(microscope, &estimate, timing);
    if (!ok && estimate.message.rfind("no volume", 0) == 0) break;  // the microscope stopped
  }
  if (ioct::host::FuseRestingPoses(estimates, pose) == 0) {
    for (const auto& estimate : estimates) {  // the last failure says why
      if (!estimate.message.empty()) *pose = estimate;
    }
    return false;
  }
  return true;
}

}  // namespace ioct::host::service
