#include "ioct/sim/dataset.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>

#include "ioct/host/axial_projection.h"
#include "ioct/host/virtual_bscan.h"
#include "ioct/sim/ascan_profile.h"
#include "ioct/sim/needle_geometry.h"
#include "ioct/sim/random_streams.h"
#include "ioct/sim/renderer.h"
#include "ioct/sim/tissue_model.h"

namespace ioct::sim {
namespace {

using nlohmann::json;

enum Label : std::uint8_t { kBackground = 0, kNeedle = 1, kIlmBand = 2, kRpe = 3 };

std::string SampleName(int n) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%05d", n);
  return buffer;
}

json Row(double k) { return std::isfinite(k) ? json(std::round(k * 100.0) / 100.0) : json(nullptr); }

// Axial offset of the tissue at continuous B-scan coordinate j (linear between B-scans).
double OffsetAt(const std::vector<double>& offsets, double j) {
  const double clamped = std::clamp(j, 0.0, static_cast<double>(offsets.size() - 1));
  const auto j0 = static_cast<std::size_t>(std::floor(clamped));
  const std::size_t j1 = std::min(j0 + 1, offsets.size() - 1);
  const double w = clamped - static_cast<double>(j0);
  return (1.0 - w) * offsets[j0] + w * offsets[j1];
}

}  // namespace

void DatasetOptions::Validate() const {
  auto reject = [](const std::string& field, const std::string& value, const std::string& expected) {
    throw std::invalid_argument("DatasetOptions::Validate: " + field + " = " + value + "; expected " +
                                expected);
  };
  if (directory.empty()) reject("directory", "''", "a folder path");
  if (count < 1 || count > 1000000) reject("count", std::to_string(count), "1 .. 1000000");
  if (scenes.empty()) reject("scenes", "[]", "at least one of air, tissue");
  if (!(lost_share >= 0.0 && lost_share <= 1.0)) reject("lost_share", std::to_string(lost_share), "0 .. 1");
  if (!(max_lost_fraction >= 0.01 && max_lost_fraction <= 0.5)) {
    reject("max_lost_fraction", std::to_string(max_lost_fraction), "0.01 .. 0.5");
  }
  if (render_threads < 1 || render_threads > 64)
    reject("render_threads", std::to_string(render_threads), "1 .. 64");
  geometry.Validate();
}

DatasetSummary ExportDataset(const DatasetOptions& options, const std::function<void(int, int)>& progress) {
  options.Validate();
  const auto start = std::chrono::steady_clock::now();
  DatasetSummary summary;
  const std::filesystem::path root(options.directory);
  for (const char* folder : {"projection", "projection_mask", "bscan", "bscan_label", "meta"}) {
    std::error_code error;
    std::filesystem::create_directories(root / folder, error);
    if (error) {
      summary.error = (root / folder).string() + ": cannot create: " + error.message();
      return summary;
    }
  }
  host::Volume volume;
  host::AxialProjection projection;
  host::VirtualBScan virtual_bscan;
  RenderOptions render_options;
  render_options.threads = options.render_threads;
  for (int n = 0; n < options.count; ++n) {
    const SceneKind kind = options.scenes[static_cast<std::size_t>(n) % options.scenes.size()];
    Xoshiro256 random(options.seed, RandomEffect::kDataset, static_cast<std::uint64_t>(n));
    SceneParameters scene = RandomScene(kind, random.Next(), options.geometry);
    if (random.Uniform() < options.lost_share) {
      scene.imaging.lost_bscan_fraction = random.Uniform(0.01, options.max_lost_fraction);
    }
    GroundTruth truth;
    RenderVolume(scene, &volume, &truth, render_options);
    const host::VolumeGeometry& g = scene.geometry;
    const std::string name = SampleName(n);

    // Projection and footprint.
    projection.Compute(volume, options.render_threads);
    cv::Mat projection16;
    projection.image().convertTo(projection16, CV_16U, 256.0);
    cv::Mat mask(g.bscan_count, g.ascan_count, CV_8U, cv::Scalar(0));
    for (int j = 0; j < g.bscan_count; ++j) {
      for (int i = 0; i < g.ascan_count; ++i)
        mask.at<std::uint8_t>(j, i) = truth.NeedleAt(i, j) ? kNeedle : 0;
    }

    // Needle-aligned virtual B-scan through the true needle line.
    const Eigen::Vector2d tip_xy = truth.p_VN_um.head<2>();
    const Eigen::Vector2d direction(std::sin(truth.theta_z_rad), std::cos(truth.theta_z_rad));
    Eigen::Vector2d line_start, line_end;
    if (!host::ClipLineToVolume(g, tip_xy, direction, &line_start, &line_end)) {
      summary.error = "sample " + name + ": the needle line misses the volume";
      return summary;
    }
    host::VirtualBScanOptions slice_options;
    slice_options.column_pitch_um = g.spacing_x_um;
    host::SampleVirtualBScan(volume, line_start, line_end, slice_options, &virtual_bscan);
    cv::Mat bscan8;
    virtual_bscan.image.convertTo(bscan8, CV_8U);
    cv::Mat label(virtual_bscan.rows(), virtual_bscan.columns(), CV_8U, cv::Scalar(kBackground));
    const TissueModel tissue(scene);
    const NeedleGeometry needle(scene.needle);
    const double n_tissue = scene.refractive_index;
    const SceneMedia media = MakeSceneMedia(scene);
    json ilm_rows = json::array(), rpe_rows = json::array(), needle_rows = json::array();
    AScanAnatomy anatomy;
    for (int c = 0; c < virtual_bscan.columns(); ++c) {
      const Eigen::Vector2d xy = virtual_bscan.column_xy_um[static_cast<std::size_t>(c)];
      double ilm_k = NAN, rpe_top_k = NAN, bruch_k = NAN, needle_top_k = NAN;
      if (virtual_bscan.column_valid[static_cast<std::size_t>(c)]) {
        const NeedleHit hit = scene.needle.present ? needle.Intersect(xy.x(), xy.y()) : NeedleHit{};
        tissue.Evaluate(xy.x(), xy.y(), OffsetAt(truth.axial_offset_um, xy.y() / g.spacing_y_um), &anatomy);
        auto k_of = [&](double z_um) {
          return anatomy.OpticalFromGeometric(z_um, n_tissue) / g.spacing_z_um;
        };
        const bool metal = hit.hit && scene.needle.kind == NeedleKind::kMetal;
        const double hidden_below_k = metal ? k_of(hit.enter_um) : INFINITY;
        if (anatomy.has_retina) {
          const double ilm = k_of(anatomy.boundary_um[0]);
          const double rpe_top = k_of(anatomy.boundary_um[media.rpe_layer]);
          const double bruch = k_of(anatomy.boundary_um[anatomy.layer_count]);
          if (ilm < hidden_below_k) ilm_k = ilm;
          if (rpe_top < hidden_below_k) {
            rpe_top_k = rpe_top;
            bruch_k = std::min(bruch, hidden_below_k);
          }
        }
        auto paint = [&](double top_k, double bottom_k, Label value) {
          const int r0 = std::max(0, static_cast<int>(std::lround(top_k)));
          const int r1 = std::min(label.rows, static_cast<int>(std::lround(bottom_k)));
          for (int r = r0; r < r1; ++r) label.at<std::uint8_t>(r, c) = value;
        };
        if (std::isfinite(ilm_k)) paint(ilm_k, std::min(ilm_k + kIlmBandPixels, hidden_below_k), kIlmBand);
        if (std::isfinite(rpe_top_k)) paint(rpe_top_k, bruch_k, kRpe);
        if (hit.hit) {
          needle_top_k = k_of(hit.enter_um);
          paint(needle_top_k, k_of(hit.exit_um) + 1.0, kNeedle);
        }
      }
      ilm_rows.push_back(Row(ilm_k));
      rpe_rows.push_back(Row(rpe_top_k));
      needle_rows.push_back(Row(needle_top_k));
    }

    json meta;
    meta["scene_kind"] = SceneKindName(kind);
    meta["seed"] = scene.seed;
    meta["needle_kind"] = NeedleKindName(scene.needle.kind);
    meta["contact_state"] = truth.contact_state;
    meta["spacing_um"] = {g.spacing_x_um, g.spacing_y_um, g.spacing_z_um};
    meta["lost_bscans"] = truth.lost_bscans;
    meta["theta_z_rad"] = truth.theta_z_rad;
    meta["theta_y_rad"] = truth.theta_y_rad;
    meta["theta_y_optical_rad"] = truth.theta_y_optical_rad;
    meta["tip_voxel"] = {truth.tip_voxel.i, truth.tip_voxel.j, truth.tip_voxel.k};
    meta["projection_tip_pixel"] = {{"column", truth.tip_voxel.i}, {"row", truth.tip_voxel.j}};
    const double tip_column =
        virtual_bscan.AlongLineUm({tip_xy.x(), tip_xy.y(), 0.0}) / virtual_bscan.column_pitch_um;
    meta["bscan_tip_pixel"] = {{"column", tip_column}, {"row", truth.tip_voxel.k}};
    meta["bscan_line_start_um"] = {line_start.x(), line_start.y()};
    meta["bscan_line_end_um"] = {line_end.x(), line_end.y()};
    meta["bscan_column_pitch_um"] = virtual_bscan.column_pitch_um;
    meta["bscan_row_pitch_um"] = virtual_bscan.row_pitch_um;
    meta["bscan_ilm_row"] = std::move(ilm_rows);
    meta["bscan_rpe_top_row"] = std::move(rpe_rows);
    meta["bscan_needle_top_row"] = std::move(needle_rows);
    meta["projection_scale"] = "uint16 = mean sample value * 256";

    const bool written = cv::imwrite((root / "projection" / (name + ".png")).string(), projection16) &&
                         cv::imwrite((root / "projection_mask" / (name + ".png")).string(), mask) &&
                         cv::imwrite((root / "bscan" / (name + ".png")).string(), bscan8) &&
                         cv::imwrite((root / "bscan_label" / (name + ".png")).string(), label);
    std::ofstream meta_file(root / "meta" / (name + ".json"));
    meta_file << meta.dump(1) << "\n";
    if (!written || !meta_file) {
      summary.error = (root / "...").string() + name + ": write failed";
      return summary;
    }
    ++summary.samples;
    if (progress) progress(n + 1, options.count);
  }
  json manifest;
  manifest["count"] = summary.samples;
  manifest["seed"] = options.seed;
  manifest["scenes"] = json::array();
  for (SceneKind kind : options.scenes) manifest["scenes"].push_back(SceneKindName(kind));
  manifest["labels"] = {{"0", "background"}, {"1", "needle"}, {"2", "ILM band"}, {"3", "RPE"}};
  manifest["ilm_band_pixels"] = kIlmBandPixels;
  std::ofstream(root / "dataset.json") << manifest.dump(1) << "\n";
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace ioct::sim
