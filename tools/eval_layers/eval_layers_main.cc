// ioct-eval-layers: how well FindLayerSurfaces (host/layer_surfaces.h) finds the ILM, the RPE's inner edge
// and Bruch's membrane (the RPE's outer edge).
//   ioct-eval-layers [--vol FILE ...] [--sim-count N] [--seed S] [--bscan-model FILE|none]
//                    [--network-weight W] [--linear] [--out-dir DIR] [--json FILE]
// Real .vol B-scans are scored against the device's own lines (ILM, BM): median / p95 absolute error in
// pixels over the columns where both have a line, and "found" = the share of the device's columns where
// the finder reports a sample (seen or interpolated). Simulated tissue B-scans (tools/sim RandomScene,
// seeds S, S+1, ...; three B-scans a volume: through the needle's tip, and a quarter of the volume to
// either side) are scored against the renderer's truth maps, the columns under a metal needle apart.
// Ground truth is read here only, never by the finder. --linear feeds the .vol's raw reflectivity instead
// of its display scaling (the finder must recognise it). Overlays: DIR/<name>.png with the finder's ILM
// (red), RPE inner (yellow), BM (green), interpolated samples (magenta) and the reference (blue dots), cut
// to 150 rows above and below the reference lines.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "ioct/hal/command_line.h"
#include "ioct/host/allocator_tuning.h"
#include "ioct/host/heidelberg_vol_reader.h"
#include "ioct/host/layer_surfaces.h"
#include "ioct/host/segmenter.h"
#include "ioct/sim/renderer.h"
#include "ioct/sim/scene_parameters.h"

namespace {

using nlohmann::json;

struct Options {
  std::vector<std::string> vol_files;
  int sim_count = 0;
  std::uint64_t seed = 3000;
  std::string bscan_model = std::string(IOCT_HOST_MODELS_DIR) + "/bscan.onnx";
  double network_weight = ioct::host::LayerSurfaceOptions{}.network_weight;
  bool linear = false;
  std::string out_dir;
  std::string json_file;
};

// Errors of one layer in one group: found / reference columns and the absolute errors of the found.
struct Score {
  int reference = 0;
  int found = 0;
  int interpolated = 0;
  std::vector<double> errors_px;
  std::vector<double> signed_px;
  void Add(float reference_px, float found_px, bool was_interpolated) {
    if (!std::isfinite(reference_px)) return;
    ++reference;
    if (!std::isfinite(found_px)) return;
    ++found;
    interpolated += was_interpolated ? 1 : 0;
    errors_px.push_back(std::abs(found_px - reference_px));
    signed_px.push_back(found_px - reference_px);
  }
  static double Quantile(std::vector<double> v, double q) {
    if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
    std::sort(v.begin(), v.end());
    return v[static_cast<std::size_t>(std::lround(q * static_cast<double>(v.size() - 1)))];
  }
  json Json() const {
    auto number = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
    return {{"reference_columns", reference},
            {"found_fraction", reference > 0 ? json(static_cast<double>(found) / reference) : json(nullptr)},
            {"interpolated_of_found",
             found > 0 ? json(static_cast<double>(interpolated) / found) : json(nullptr)},
            {"median_px", number(Quantile(errors_px, 0.5))},
            {"p95_px", number(Quantile(errors_px, 0.95))},
            {"median_signed_px", number(Quantile(signed_px, 0.5))}};
  }
};

void Overlay(const std::string& path, const cv::Mat& image01, const ioct::host::LayerBoundaries& found,
             const std::vector<const std::vector<float>*>& references) {
  cv::Mat gray;
  image01.convertTo(gray, CV_8U, 255.0);
  cv::Mat rgb;
  cv::cvtColor(gray, rgb, cv::COLOR_GRAY2BGR);
  auto put = [&](int c, float row, cv::Vec3b colour) {
    if (!std::isfinite(row)) return;
    const int r = static_cast<int>(std::lround(row));
    if (r >= 0 && r < rgb.rows) rgb.at<cv::Vec3b>(r, c) = colour;
  };
  for (int c = 0; c < rgb.cols; ++c) {
    const auto cc = static_cast<std::size_t>(c);
    for (const auto* reference : references) {
      if (c % 3 == 0) put(c, (*reference)[cc] + 2.0f, {255, 128, 0});
    }
    const cv::Vec3b magenta{255, 0, 255};
    put(c, found.ilm_px[cc], found.ilm_interpolated[cc] ? magenta : cv::Vec3b{0, 0, 255});
    put(c, found.rpe_inner_px[cc], found.rpe_interpolated[cc] ? magenta : cv::Vec3b{0, 255, 255});
    put(c, found.rpe_outer_px[cc], found.rpe_interpolated[cc] ? magenta : cv::Vec3b{0, 255, 0});
  }
  // Only the rows around the references (a simulated volume is mostly vitreous).
  float top = static_cast<float>(rgb.rows), bottom = 0.0f;
  for (const auto* reference : references) {
    for (const float row : *reference) {
      if (std::isfinite(row)) {
        top = std::min(top, row);
        bottom = std::max(bottom, row);
      }
    }
  }
  const int first = std::clamp(static_cast<int>(top) - 150, 0, rgb.rows - 1);
  const int last = std::clamp(static_cast<int>(bottom) + 150, first + 1, rgb.rows);
  cv::imwrite(path, bottom > top ? rgb.rowRange(first, last) : rgb);
}

std::unique_ptr<ioct::host::Segmenter> Network(const Options& options) {
  if (options.bscan_model == "none") return nullptr;
  ioct::host::SegmenterOptions segmenter;
  segmenter.model_path = options.bscan_model;
  return ioct::host::MakeSegmenter(segmenter);
}

int Run(const Options& options) {
  auto network = Network(options);
  ioct::host::LayerSurfaceOptions surface;
  surface.network_weight = options.network_weight;
  ioct::host::LayerSurfaceWorkspace workspace;
  ioct::host::LayerBoundaries found;
  ioct::host::LayerSurfaceSummary summary;
  ioct::host::SegmentationOutput segmentation;
  std::map<std::string, Score> scores;
  std::vector<double> surface_ms;
  int failures = 0;
  auto find = [&](const cv::Mat& network_input, const cv::Mat& finder_input,
                  const ioct::host::BScanSpacing& spacing) {
    const ioct::host::SegmentationOutput* evidence = nullptr;
    if (network != nullptr && network->Segment(network_input, &segmentation).ok) evidence = &segmentation;
    const bool ok = ioct::host::FindLayerSurfaces(finder_input, spacing, surface, evidence, nullptr, &found,
                                                  &summary, &workspace);
    surface_ms.push_back(summary.elapsed_ms);
    failures += ok ? 0 : 1;
    return ok;
  };
  for (const std::string& file : options.vol_files) {
    ioct::host::HeidelbergVol vol;
    if (const auto status = ioct::host::ReadHeidelbergVol(file, &vol); !status.ok()) {
      std::cerr << "ioct-eval-layers: " << file << ": " << status.message() << "\n";
      return 2;
    }
    const std::string name = file.substr(file.find_last_of('/') + 1);
    for (std::size_t b = 0; b < vol.bscans.size(); ++b) {
      const auto& bscan = vol.bscans[b];
      cv::Mat display;
      ioct::host::DisplayScaled(bscan.reflectivity, &display);
      (void)find(display, options.linear ? bscan.reflectivity : display,
                 {vol.header.spacing_z_um, vol.header.spacing_x_um});
      for (std::size_t c = 0; c < found.column_count(); ++c) {
        for (const std::string& group : {std::string("real"), "real/" + name}) {
          scores[group + "/ilm"].Add(bscan.ilm_px[c], found.ilm_px[c], found.ilm_interpolated[c] != 0);
          scores[group + "/bm"].Add(bscan.bm_px[c], found.rpe_outer_px[c], found.rpe_interpolated[c] != 0);
        }
      }
      if (!options.out_dir.empty()) {
        Overlay(options.out_dir + "/" + name + "_" + std::to_string(b) + ".png", display, found,
                {&bscan.ilm_px, &bscan.bm_px});
      }
    }
  }
  ioct::host::Volume volume;
  ioct::sim::GroundTruth truth;
  for (int n = 0; n < options.sim_count; ++n) {
    const ioct::sim::SceneParameters scene =
        ioct::sim::RandomScene(ioct::sim::SceneKind::kTissue, options.seed + static_cast<std::uint64_t>(n));
    ioct::sim::RenderVolume(scene, &volume, &truth, {.threads = 2});
    const ioct::host::VolumeGeometry& g = volume.geometry();
    const double full = volume.sample_type() == ioct::host::SampleType::kUint8 ? 255.0 : 65535.0;
    const int tip_j = std::clamp(static_cast<int>(std::lround(truth.tip_voxel.j)), 0, g.bscan_count - 1);
    const bool metal = scene.needle.kind != ioct::sim::NeedleKind::kGlass;
    int slice = 0;
    for (const int j : {tip_j, (tip_j + g.bscan_count / 4) % g.bscan_count,
                        (tip_j + 3 * g.bscan_count / 4) % g.bscan_count}) {
      cv::Mat image(g.samples_per_ascan, g.ascan_count, CV_32F);
      for (int k = 0; k < g.samples_per_ascan; ++k) {
        for (int i = 0; i < g.ascan_count; ++i)
          image.at<float>(k, i) = static_cast<float>(volume.At(i, j, k) / full);
      }
      if (!find(image, image, {g.spacing_z_um, g.spacing_x_um})) continue;
      std::vector<float> ilm(static_cast<std::size_t>(g.ascan_count)), bruch(ilm), rpe_top(ilm);
      for (int i = 0; i < g.ascan_count; ++i) {
        const auto c = static_cast<std::size_t>(i);
        ilm[c] = truth.At(truth.ilm_k, i, j);
        bruch[c] = truth.At(truth.bruch_k, i, j);
        rpe_top[c] = truth.At(truth.rpe_top_k, i, j);
        const std::string group = metal && truth.NeedleAt(i, j) ? "sim/under-needle" : "sim/clear";
        for (const std::string& g2 : {std::string("sim"), group}) {
          scores[g2 + "/ilm"].Add(ilm[c], found.ilm_px[c], found.ilm_interpolated[c] != 0);
          scores[g2 + "/rpe_inner"].Add(rpe_top[c], found.rpe_inner_px[c], found.rpe_interpolated[c] != 0);
          scores[g2 + "/bm"].Add(bruch[c], found.rpe_outer_px[c], found.rpe_interpolated[c] != 0);
        }
      }
      if (!options.out_dir.empty() && slice == 0 && n < 6) {
        cv::Mat shown;
        cv::min(image * 2.0, 1.0, shown);
        Overlay(
            options.out_dir + "/sim_" + std::to_string(options.seed + static_cast<std::uint64_t>(n)) + ".png",
            shown, found, {&ilm, &bruch});
      }
      ++slice;
    }
  }
  json out;
  for (const auto& [group, score] : scores) out["groups"][group] = score.Json();
  out["surfaces_ms"] = {{"median", Score::Quantile(surface_ms, 0.5)},
                        {"p95", Score::Quantile(surface_ms, 0.95)}};
  out["bscans_failed"] = failures;
  out["network"] = network ? network->description() : "none";
  out["network_weight"] = options.network_weight;
  std::printf("%-36s %9s %7s %7s %9s %8s %8s\n", "group/layer", "columns", "found", "interp", "median", "p95",
              "signed");
  for (const auto& [group, score] : scores) {
    std::printf("%-36s %9d %6.1f%% %6.1f%% %7.2fpx %6.2fpx %6.2fpx\n", group.c_str(), score.reference,
                score.reference ? 100.0 * score.found / score.reference : 0.0,
                score.found ? 100.0 * score.interpolated / score.found : 0.0,
                Score::Quantile(score.errors_px, 0.5), Score::Quantile(score.errors_px, 0.95),
                Score::Quantile(score.signed_px, 0.5));
  }
  std::printf("surfaces: median %.1f ms, p95 %.1f ms over %zu B-scans (%d failed)\n",
              Score::Quantile(surface_ms, 0.5), Score::Quantile(surface_ms, 0.95), surface_ms.size(),
              failures);
  if (!options.json_file.empty()) std::ofstream(options.json_file) << out.dump(2) << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (const auto tuning = ioct::host::TuneAllocatorForLargeBuffers(); !tuning.applied)
    std::cerr << "ioct-eval-layers: warning: " << tuning.message << "\n";
  Options options;
  try {
    for (int n = 1; n < argc; ++n) {
      const std::string flag = argv[n];
      auto value = [&]() -> std::string {
        if (n + 1 >= argc) throw std::invalid_argument(flag + " needs a value");
        return argv[++n];
      };
      if (flag == "--vol") {
        options.vol_files.push_back(value());
      } else if (flag == "--sim-count") {
        options.sim_count = ioct::hal::ParseInt(flag, value(), 0, 100000);
      } else if (flag == "--seed") {
        options.seed = ioct::hal::ParseUnsigned(flag, value());
      } else if (flag == "--bscan-model") {
        options.bscan_model = value();
      } else if (flag == "--network-weight") {
        options.network_weight = ioct::hal::ParseNumber(flag, value(), 0.0, 10.0);
      } else if (flag == "--linear") {
        options.linear = true;
      } else if (flag == "--out-dir") {
        options.out_dir = value();
      } else if (flag == "--json") {
        options.json_file = value();
      } else {
        throw std::invalid_argument(
            "unknown argument '" + flag +
            "'; expected --vol, --sim-count, --seed, --bscan-model, --network-weight, "
            "--linear, --out-dir, --json");
      }
    }
    if (options.vol_files.empty() && options.sim_count <= 0) {
      throw std::invalid_argument("nothing to evaluate: give --vol FILE and/or --sim-count N (> 0)");
    }
    return Run(options);
  } catch (const std::exception& error) {
    std::cerr << "ioct-eval-layers: " << error.what() << "\n";
    return 2;
  }
}
