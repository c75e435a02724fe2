// The parts of the host service that ioct-hostd's config describes, built from it (hostd_config.h): the
// networks' pose estimator and layer probe, the navigation's options and the approval key. Apart from the
// parsing in hostd_config.cc, which reads no model and needs no vision code (its fuzz target compiles that
// file alone).
#include <memory>
#include <stdexcept>
#include <string>

#include "ioct/host/intensity_bscan_classifier.h"
#include "ioct/host/service/hostd_config.h"

namespace ioct::host::service {

std::unique_ptr<ioct::host::NeedlePoseEstimator> ModelsConfig::MakePoseEstimator() const {
  try {
    ioct::host::NeedlePoseOptions options;
    options.threads = threads;
    options.fit_tip_in_volume = fit_tip_in_volume;
    return std::make_unique<ioct::host::NeedlePoseEstimator>(ioct::host::MakeSegmenter(ProjectionOptions()),
                                                             ioct::host::MakeBScanClasses(BScanOptions()),
                                                             options);
  } catch (const std::exception& error) {
    throw std::invalid_argument(std::string("models: ") + error.what());
  }
}

std::unique_ptr<ioct::host::LayerProbe> ModelsConfig::MakeLayerProbe() const {
  try {
    return std::make_unique<ioct::host::LayerProbe>(ioct::host::MakeBScanClasses(BScanOptions()));
  } catch (const std::exception& error) {
    throw std::invalid_argument(std::string("models: ") + error.what());
  }
}

NavigationOptions NavigationConfig::Options(const Eigen::Vector3d& tip_offset_N_um) const {
  NavigationOptions options;
  options.planner.refraction = refraction;
  options.safety.require_subretinal_target = require_subretinal_target;
  options.correction.threshold_um = correction_threshold_um;
  options.staged = staged;
  options.stop_before_contact = stop_before_contact;
  options.fuse_odometry = fuse_odometry;
  options.volumes_at_rest = volumes_at_rest;
  options.tip_offset_N_um = tip_offset_N_um;
  options.Validate();
  return options;
}

ioct::proto::ApprovalKey ApprovalConfig::LoadKey() const {
  try {
    return ioct::proto::ApprovalKey::FromFile(key_file);
  } catch (const std::exception& error) {
    throw std::invalid_argument(std::string("approval.key_file: ") + error.what());
  }
}

}  // namespace ioct::host::service
