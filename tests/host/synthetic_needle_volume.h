#pragma once
// A synthetic iOCT volume with a known needle, for the pipeline tests: flat retina (background 100,
// ILM band 160, RPE band 200), a needle as a capsule of radius 40 um (250) whose hemispherical front is
// the tip, and its shadow (20) below it in every A-scan it crosses. Independent of the simulator.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "ioct/host/volume.h"

namespace ioct::host::testing {

struct SyntheticNeedle {
  Eigen::Vector3d p_VN_um{700.0, 600.0, 600.0};  // innermost point of the needle, optical depth
  double theta_z_rad = 0.3;
  double theta_y_rad = 0.25;
  double radius_um = 40.0;
  double shaft_length_um = 4000.0;
  bool with_needle = true;
};

inline VolumeGeometry SyntheticGeometry() {
  VolumeGeometry g;
  g.ascan_count = 280;
  g.bscan_count = 60;
  g.samples_per_ascan = 320;
  g.spacing_x_um = 5.0;
  g.spacing_y_um = 20.0;
  g.spacing_z_um = 4.0;
  return g;
}

inline constexpr double kIlmDepthUm = 500.0;
inline constexpr double kRpeDepthUm = 900.0;

inline void RenderSyntheticNeedle(const SyntheticNeedle& needle, Volume* volume,
                                  const VolumeGeometry& g = SyntheticGeometry()) {
  volume->Reset(g, SampleType::kUint8);
  const Eigen::Vector3d d(std::cos(needle.theta_y_rad) * std::sin(needle.theta_z_rad),
                          std::cos(needle.theta_y_rad) * std::cos(needle.theta_z_rad),
                          std::sin(needle.theta_y_rad));
  const Eigen::Vector3d front = needle.p_VN_um - needle.radius_um * d;  // axis end
  const Eigen::Vector3d back = front - needle.shaft_length_um * d;
  auto data = volume->u8();
  for (int j = 0; j < g.bscan_count; ++j) {
    for (int i = 0; i < g.ascan_count; ++i) {
      std::uint8_t* a = data.data() + g.ascan_offset(i, j);
      bool shadow = false;
      for (int k = 0; k < g.samples_per_ascan; ++k) {
        const Eigen::Vector3d p(i * g.spacing_x_um, j * g.spacing_y_um, k * g.spacing_z_um);
        std::uint8_t value = 100;
        const double z = p.z();
        if (z >= kIlmDepthUm && z < kIlmDepthUm + 16.0) value = 160;
        if (z >= kRpeDepthUm && z < kRpeDepthUm + 32.0) value = 200;
        if (needle.with_needle) {
          const double t = std::clamp((p - back).dot(d), 0.0, needle.shaft_length_um);
          const bool inside = (p - (back + t * d)).norm() <= needle.radius_um;
          if (inside) {
            value = 250;
            shadow = true;
          } else if (shadow) {
            value = 20;
          }
        }
        a[k] = value;
      }
    }
  }
}

}  // namespace ioct::host::testing
