#pragma once
// Small scans for the simulator's tests: the paper's field of view (2.5 x 2.5 x 3.38 mm) at coarser
// lateral sampling, so a volume renders in milliseconds.
#include "ioct/host/volume.h"
#include "ioct/sim/scene_parameters.h"

namespace ioct::sim::testing {

inline host::VolumeGeometry SmallGeometry() {
  host::VolumeGeometry g;
  g.ascan_count = 200;
  g.bscan_count = 20;
  g.samples_per_ascan = 1024;
  g.spacing_x_um = 12.5;
  g.spacing_y_um = 125.0;
  g.spacing_z_um = 3.3;
  return g;
}

// A tissue scene with a flat retina, no vessels, and a horizontal metal needle along +Y above it.
inline SceneParameters FlatTissueScene() {
  SceneParameters scene;
  scene.kind = SceneKind::kTissue;
  scene.seed = 7;
  scene.geometry = SmallGeometry();
  scene.vitreous.present = true;
  scene.vitreous.surface_depth_um = 300.0;
  scene.retina.curvature_radius_um = 1e9;
  scene.retina.undulation_amplitude_um = 0.0;
  scene.retina.thickness_variation = 0.0;
  scene.retina.bruch_depth_um = 1500.0;
  scene.needle.p_VN_um = {1250.0, 1500.0, 900.0};
  scene.needle.theta_z_rad = 0.0;
  scene.needle.theta_y_rad = 0.0;
  scene.imaging.focus_depth_um = 1700.0;
  return scene;
}

}  // namespace ioct::sim::testing
