#include "ioct/host/virtual_bscan.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "ioct/proto/check.h"

namespace ioct::host {
namespace {

constexpr double kEdgeToleranceVoxels = 1e-6;

// out[k] = sum of the four weighted A-scans; the four pointers may coincide.
template <typename Sample>
void BlendAscans(const Sample* __restrict a00, const Sample* __restrict a10, const Sample* __restrict a01,
                 const Sample* __restrict a11, float w00, float w10, float w01, float w11, int samples,
                 float* __restrict out) {
  for (int k = 0; k < samples; ++k) {
    out[k] = w00 * static_cast<float>(a00[k]) + w10 * static_cast<float>(a10[k]) +
             w01 * static_cast<float>(a01[k]) + w11 * static_cast<float>(a11[k]);
  }
}

// Columns are computed kTileColumns at a time, each contiguous along depth in a small (L2-resident)
// tile, then written row by row: each output row receives kTileColumns contiguous floats (one cache line).
constexpr int kTileColumns = 16;

// After column c: when c closes a tile (or is the last column), writes the tile into the image rows.
void FlushTileIfFull(int c, int columns, int samples, VirtualBScan* out) {
  if ((c + 1) % kTileColumns != 0 && c + 1 != columns) return;
  const int first = c - c % kTileColumns;
  const int width = c - first + 1;
  const float* tile = out->column_major_scratch.ptr<float>(0);
  const std::size_t tile_step = out->column_major_scratch.step1();
  for (int k = 0; k < samples; ++k) {
    float* row = out->image.ptr<float>(k) + first;
    for (int t = 0; t < width; ++t) row[t] = tile[t * tile_step + k];
  }
}

}  // namespace

void VirtualBScanOptions::Validate() const {
  if (!std::isfinite(column_pitch_um) || column_pitch_um <= 0.0) {
    throw std::invalid_argument("VirtualBScanOptions::Validate: column_pitch_um = " +
                                std::to_string(column_pitch_um) + "; expected a finite value > 0 um");
  }
  if (max_columns < 1) {
    throw std::invalid_argument(
        "VirtualBScanOptions::Validate: max_columns = " + std::to_string(max_columns) + "; expected >= 1");
  }
}

Eigen::Vector4d VolumeExtentXyUm(const VolumeGeometry& geometry) {
  return {0.0, 0.0, (geometry.ascan_count - 1) * geometry.spacing_x_um,
          (geometry.bscan_count - 1) * geometry.spacing_y_um};
}

bool ClipLineToVolume(const VolumeGeometry& geometry, const Eigen::Vector2d& point_xy_um,
                      const Eigen::Vector2d& direction_xy, Eigen::Vector2d* start_xy_um,
                      Eigen::Vector2d* end_xy_um) {
  const double norm = direction_xy.norm();
  if (!(norm > 0.0) || !point_xy_um.allFinite() || !std::isfinite(norm)) return false;
  const Eigen::Vector2d d = direction_xy / norm;
  const Eigen::Vector4d extent = VolumeExtentXyUm(geometry);
  // Liang-Barsky slab clipping of p + t d against [x0, x1] x [y0, y1].
  double t_min = -std::numeric_limits<double>::infinity();
  double t_max = std::numeric_limits<double>::infinity();
  for (int axis = 0; axis < 2; ++axis) {
    const double low = extent[axis];
    const double high = extent[axis + 2];
    if (std::abs(d[axis]) < 1e-12) {
      if (point_xy_um[axis] < low - 1e-9 || point_xy_um[axis] > high + 1e-9) return false;
      continue;
    }
    double t0 = (low - point_xy_um[axis]) / d[axis];
    double t1 = (high - point_xy_um[axis]) / d[axis];
    if (t0 > t1) std::swap(t0, t1);
    t_min = std::max(t_min, t0);
    t_max = std::min(t_max, t1);
  }
  if (t_min > t_max) return false;
  *start_xy_um = point_xy_um + t_min * d;
  *end_xy_um = point_xy_um + t_max * d;
  return true;
}

bool PresentBScanWeights(const Volume& volume, double j, int* j0, int* j1, double* w1, double* span_um) {
  const VolumeGeometry& g = volume.geometry();
  const int count = g.bscan_count;
  if (!std::isfinite(j) || j < -kEdgeToleranceVoxels || j > count - 1 + kEdgeToleranceVoxels) return false;
  const double jc = std::clamp(j, 0.0, static_cast<double>(count - 1));
  // Nearest present B-scan at or below jc, and at or above it.
  int below = static_cast<int>(std::floor(jc));
  while (below >= 0 && !volume.bscan_present(below)) --below;
  int above = static_cast<int>(std::ceil(jc));
  while (above < count && !volume.bscan_present(above)) ++above;
  const bool has_below = below >= 0;
  const bool has_above = above < count;
  if (!has_below && !has_above) return false;
  if (has_below && has_above) {
    *j0 = below;
    *j1 = above;
    *w1 = above == below ? 0.0 : (jc - below) / static_cast<double>(above - below);
    *span_um = (above - below) * g.spacing_y_um;
  } else {
    const int only = has_below ? below : above;
    *j0 = only;
    *j1 = only;
    *w1 = 0.0;
    *span_um = 2.0 * std::abs(jc - only) * g.spacing_y_um;
  }
  return true;
}

void SampleVirtualBScan(const Volume& volume, const Eigen::Vector2d& start_xy_um,
                        const Eigen::Vector2d& end_xy_um, const VirtualBScanOptions& options,
                        VirtualBScan* out) {
  options.Validate();
  IOCT_CHECK(out != nullptr, std::string("SampleVirtualBScan: out is null"));
  if (!start_xy_um.allFinite() || !end_xy_um.allFinite()) {
    throw std::invalid_argument("SampleVirtualBScan: line end points must be finite (got start (" +
                                std::to_string(start_xy_um.x()) + ", " + std::to_string(start_xy_um.y()) +
                                "), end (" + std::to_string(end_xy_um.x()) + ", " +
                                std::to_string(end_xy_um.y()) + ") um)");
  }
  const VolumeGeometry& g = volume.geometry();
  const Eigen::Vector2d delta = end_xy_um - start_xy_um;
  const double length_um = delta.norm();
  const long wanted = static_cast<long>(std::floor(length_um / options.column_pitch_um + 1e-9)) + 1;
  const int columns = static_cast<int>(std::min<long>(wanted, options.max_columns));
  const int samples = g.samples_per_ascan;

  out->start_xy_um = start_xy_um;
  out->direction_xy = length_um > 0.0 ? Eigen::Vector2d(delta / length_um) : Eigen::Vector2d::UnitY();
  out->column_pitch_um = options.column_pitch_um;
  out->row_pitch_um = g.spacing_z_um;
  out->column_xy_um.resize(static_cast<std::size_t>(columns));
  out->column_valid.resize(static_cast<std::size_t>(columns));
  out->column_bscan_span_um.resize(static_cast<std::size_t>(columns));
  out->column_major_scratch.create(kTileColumns, samples, CV_32F);
  out->image.create(samples, columns, CV_32F);

  const bool is_u8 = volume.sample_type() == SampleType::kUint8;
  const std::uint8_t* u8 = is_u8 ? volume.u8().data() : nullptr;
  const std::uint16_t* u16 = is_u8 ? nullptr : volume.u16().data();
  for (int c = 0; c < columns; ++c) {
    const Eigen::Vector2d xy = start_xy_um + (c * options.column_pitch_um) * out->direction_xy;
    out->column_xy_um[static_cast<std::size_t>(c)] = xy;
    float* column = out->column_major_scratch.ptr<float>(c % kTileColumns);
    const double i = xy.x() / g.spacing_x_um;
    int j0 = 0;
    int j1 = 0;
    double wj = 0.0;
    double span_um = 0.0;
    const bool inside_x = i >= -kEdgeToleranceVoxels && i <= g.ascan_count - 1 + kEdgeToleranceVoxels;
    if (!inside_x || !PresentBScanWeights(volume, xy.y() / g.spacing_y_um, &j0, &j1, &wj, &span_um)) {
      out->column_valid[static_cast<std::size_t>(c)] = 0;
      out->column_bscan_span_um[static_cast<std::size_t>(c)] = std::numeric_limits<float>::infinity();
      std::fill(column, column + samples, 0.0f);
      FlushTileIfFull(c, columns, samples, out);
      continue;
    }
    const double ic = std::clamp(i, 0.0, static_cast<double>(g.ascan_count - 1));
    const int i0 = std::min(static_cast<int>(std::floor(ic)), std::max(g.ascan_count - 2, 0));
    const int i1 = std::min(i0 + 1, g.ascan_count - 1);
    const double wi = i1 == i0 ? 0.0 : ic - i0;
    const float w00 = static_cast<float>((1.0 - wi) * (1.0 - wj));
    const float w10 = static_cast<float>(wi * (1.0 - wj));
    const float w01 = static_cast<float>((1.0 - wi) * wj);
    const float w11 = static_cast<float>(wi * wj);
    if (is_u8) {
      BlendAscans(u8 + g.ascan_offset(i0, j0), u8 + g.ascan_offset(i1, j0), u8 + g.ascan_offset(i0, j1),
                  u8 + g.ascan_offset(i1, j1), w00, w10, w01, w11, samples, column);
    } else {
      BlendAscans(u16 + g.ascan_offset(i0, j0), u16 + g.ascan_offset(i1, j0), u16 + g.ascan_offset(i0, j1),
                  u16 + g.ascan_offset(i1, j1), w00, w10, w01, w11, samples, column);
    }
    out->column_valid[static_cast<std::size_t>(c)] = 1;
    out->column_bscan_span_um[static_cast<std::size_t>(c)] = static_cast<float>(span_um);
    FlushTileIfFull(c, columns, samples, out);
  }
}

}  // namespace ioct::host
