#include "ioct/host/plane_slice.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "ioct/proto/check.h"

namespace ioct::host {
namespace {

constexpr double kEdgeTolerance = 1e-6;

template <typename Sample>
double Trilinear(const Sample* data, const VolumeGeometry& g, int i0, int i1, double wi, int j0, int j1,
                 double wj, int k0, int k1, double wk) {
  auto line = [&](int i, int j) {
    const Sample* a = data + g.ascan_offset(i, j);
    return (1.0 - wk) * a[k0] + wk * a[k1];
  };
  const double y0 = (1.0 - wi) * line(i0, j0) + wi * line(i1, j0);
  const double y1 = (1.0 - wi) * line(i0, j1) + wi * line(i1, j1);
  return (1.0 - wj) * y0 + wj * y1;
}

// Lower grid index and weight for a continuous coordinate in [0, size - 1] (already checked).
void Bracket(double x, int size, int* x0, int* x1, double* w) {
  const double xc = std::clamp(x, 0.0, static_cast<double>(size - 1));
  *x0 = std::min(static_cast<int>(std::floor(xc)), std::max(size - 2, 0));
  *x1 = std::min(*x0 + 1, size - 1);
  *w = *x1 == *x0 ? 0.0 : xc - *x0;
}

}  // namespace

void PlaneSliceOptions::Validate() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("PlaneSliceOptions::Validate: " + what);
  };
  if (!origin_um.allFinite()) fail("origin_um must be finite");
  if (!axis_u.allFinite() || std::abs(axis_u.norm() - 1.0) > 1e-6)
    fail("axis_u must be a unit vector (norm " + std::to_string(axis_u.norm()) + ")");
  if (!axis_v.allFinite() || std::abs(axis_v.norm() - 1.0) > 1e-6)
    fail("axis_v must be a unit vector (norm " + std::to_string(axis_v.norm()) + ")");
  if (std::abs(axis_u.dot(axis_v)) > 1e-6)
    fail("axis_u and axis_v must be orthogonal (dot " + std::to_string(axis_u.dot(axis_v)) + ")");
  if (columns < 1 || columns > 16384) fail("columns = " + std::to_string(columns) + "; expected 1..16384");
  if (rows < 1 || rows > 16384) fail("rows = " + std::to_string(rows) + "; expected 1..16384");
  if (!std::isfinite(pitch_u_um) || pitch_u_um <= 0.0)
    fail("pitch_u_um = " + std::to_string(pitch_u_um) + "; expected a finite value > 0 um");
  if (!std::isfinite(pitch_v_um) || pitch_v_um <= 0.0)
    fail("pitch_v_um = " + std::to_string(pitch_v_um) + "; expected a finite value > 0 um");
}

PlaneSliceOptions VerticalPlaneThroughLine(const VolumeGeometry& geometry, const Eigen::Vector2d& start_xy_um,
                                           const Eigen::Vector2d& end_xy_um, double pitch_um) {
  PlaneSliceOptions plane;
  const Eigen::Vector2d delta = end_xy_um - start_xy_um;
  const double length = delta.norm();
  const Eigen::Vector2d d = length > 0.0 ? Eigen::Vector2d(delta / length) : Eigen::Vector2d::UnitY();
  plane.origin_um = {start_xy_um.x(), start_xy_um.y(), 0.0};
  plane.axis_u = {d.x(), d.y(), 0.0};
  plane.axis_v = Eigen::Vector3d::UnitZ();
  plane.pitch_u_um = pitch_um;
  plane.pitch_v_um = geometry.spacing_z_um;
  plane.columns = static_cast<int>(std::floor(length / pitch_um + 1e-9)) + 1;
  plane.rows = geometry.samples_per_ascan;
  return plane;
}

void SamplePlaneSlice(const Volume& volume, const PlaneSliceOptions& options, PlaneSlice* out) {
  options.Validate();
  IOCT_CHECK(out != nullptr, std::string("SamplePlaneSlice: out is null"));
  const VolumeGeometry& g = volume.geometry();
  out->plane = options;
  out->image.create(options.rows, options.columns, CV_32F);
  out->valid.create(options.rows, options.columns, CV_8U);

  // Nearest present B-scan at or below / at or above each j (-1 / bscan_count when none).
  auto& previous = out->previous_present_scratch;
  auto& next = out->next_present_scratch;
  previous.resize(static_cast<std::size_t>(g.bscan_count));
  next.resize(static_cast<std::size_t>(g.bscan_count));
  int last = -1;
  for (int j = 0; j < g.bscan_count; ++j) {
    if (volume.bscan_present(j)) last = j;
    previous[static_cast<std::size_t>(j)] = last;
  }
  last = g.bscan_count;
  for (int j = g.bscan_count - 1; j >= 0; --j) {
    if (volume.bscan_present(j)) last = j;
    next[static_cast<std::size_t>(j)] = last;
  }

  const bool is_u8 = volume.sample_type() == SampleType::kUint8;
  const std::uint8_t* u8 = is_u8 ? volume.u8().data() : nullptr;
  const std::uint16_t* u16 = is_u8 ? nullptr : volume.u16().data();
  for (int r = 0; r < options.rows; ++r) {
    float* row = out->image.ptr<float>(r);
    std::uint8_t* valid = out->valid.ptr<std::uint8_t>(r);
    for (int c = 0; c < options.columns; ++c) {
      const Eigen::Vector3d p = out->PointFromPixel(c, r);
      const double i = p.x() / g.spacing_x_um;
      const double j = p.y() / g.spacing_y_um;
      const double k = p.z() / g.spacing_z_um;
      const bool inside = i >= -kEdgeTolerance && i <= g.ascan_count - 1 + kEdgeTolerance &&
                          j >= -kEdgeTolerance && j <= g.bscan_count - 1 + kEdgeTolerance &&
                          k >= -kEdgeTolerance && k <= g.samples_per_ascan - 1 + kEdgeTolerance;
      int j0 = -1;
      int j1 = g.bscan_count;
      double wj = 0.0;
      if (inside) {
        const double jc = std::clamp(j, 0.0, static_cast<double>(g.bscan_count - 1));
        j0 = previous[static_cast<std::size_t>(std::floor(jc))];
        j1 = next[static_cast<std::size_t>(std::ceil(jc))];
        if (j0 < 0) j0 = j1;
        if (j1 >= g.bscan_count) j1 = j0;
        wj = j1 == j0 ? 0.0 : (jc - j0) / static_cast<double>(j1 - j0);
      }
      if (!inside || j0 < 0 || j0 >= g.bscan_count) {
        row[c] = 0.0f;
        valid[c] = 0;
        continue;
      }
      int i0, i1, k0, k1;
      double wi, wk;
      Bracket(i, g.ascan_count, &i0, &i1, &wi);
      Bracket(k, g.samples_per_ascan, &k0, &k1, &wk);
      const double value = is_u8 ? Trilinear(u8, g, i0, i1, wi, j0, j1, wj, k0, k1, wk)
                                 : Trilinear(u16, g, i0, i1, wi, j0, j1, wj, k0, k1, wk);
      row[c] = static_cast<float>(value);
      valid[c] = 255;
    }
  }
}

}  // namespace ioct::host
