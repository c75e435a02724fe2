#include "ioct/sim/dataset.h"

#include <doctest/doctest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "sim_test_scenes.h"

namespace ioct::sim {

TEST_CASE("ExportDataset writes projection, mask, virtual B-scan, labels and metadata per sample") {
  DatasetOptions options;
  options.directory =
      (std::filesystem::temp_directory_path() / ("ioct_sim_dataset_" + std::to_string(getpid()))).string();
  options.count = 4;
  options.seed = 3;
  options.lost_share = 0.5;
  options.geometry = testing::SmallGeometry();
  int last_progress = 0;
  const DatasetSummary summary = ExportDataset(options, [&](int done, int count) {
    CHECK(done == last_progress + 1);
    CHECK(count == 4);
    last_progress = done;
  });
  REQUIRE_MESSAGE(summary.error.empty(), summary.error);
  CHECK(summary.samples == 4);
  const std::filesystem::path root(options.directory);
  int needle_label_pixels = 0, rpe_label_pixels = 0;
  for (const char* name : {"00000", "00001", "00002", "00003"}) {
    const cv::Mat projection =
        cv::imread((root / "projection" / (std::string(name) + ".png")).string(), cv::IMREAD_UNCHANGED);
    const cv::Mat mask =
        cv::imread((root / "projection_mask" / (std::string(name) + ".png")).string(), cv::IMREAD_UNCHANGED);
    const cv::Mat bscan =
        cv::imread((root / "bscan" / (std::string(name) + ".png")).string(), cv::IMREAD_UNCHANGED);
    const cv::Mat label =
        cv::imread((root / "bscan_label" / (std::string(name) + ".png")).string(), cv::IMREAD_UNCHANGED);
    REQUIRE(projection.type() == CV_16U);
    CHECK(projection.rows == 20);
    CHECK(projection.cols == 200);
    CHECK(mask.size() == projection.size());
    CHECK(cv::countNonZero(mask) > 0);
    REQUIRE(bscan.rows == 1024);
    CHECK(label.size() == bscan.size());
    double max_label = 0.0;
    cv::minMaxLoc(label, nullptr, &max_label);
    CHECK(max_label <= 3.0);
    needle_label_pixels += cv::countNonZero(label == 1);
    rpe_label_pixels += cv::countNonZero(label == 3);
    std::ifstream in(root / "meta" / (std::string(name) + ".json"));
    const nlohmann::json meta = nlohmann::json::parse(in);
    CHECK(meta["bscan_ilm_row"].size() == static_cast<std::size_t>(bscan.cols));
    const double tip_column = meta["bscan_tip_pixel"]["column"].get<double>();
    const double tip_row = meta["bscan_tip_pixel"]["row"].get<double>();
    CHECK(tip_column >= 0.0);
    CHECK(tip_column <= bscan.cols);
    // The needle label reaches the tip: a needle pixel within 3 px of the tip pixel.
    bool near_tip = false;
    for (int r = static_cast<int>(tip_row) - 3; r <= static_cast<int>(tip_row) + 3; ++r) {
      for (int c = static_cast<int>(tip_column) - 3; c <= static_cast<int>(tip_column) + 3; ++c) {
        if (r >= 0 && r < label.rows && c >= 0 && c < label.cols && label.at<std::uint8_t>(r, c) == 1)
          near_tip = true;
      }
    }
    CHECK_MESSAGE(near_tip, name);
  }
  CHECK(needle_label_pixels > 100);
  CHECK(rpe_label_pixels > 100);
  CHECK(std::filesystem::exists(root / "dataset.json"));
  std::filesystem::remove_all(root);
}

TEST_CASE("DatasetOptions rejects an empty folder, no scenes and a zero count") {
  DatasetOptions options;
  CHECK_THROWS_WITH_AS(options.Validate(), doctest::Contains("directory"), std::invalid_argument);
  options.directory = "/tmp/x";
  options.scenes.clear();
  CHECK_THROWS_WITH_AS(options.Validate(), doctest::Contains("scenes"), std::invalid_argument);
  options.scenes = {SceneKind::kAir};
  options.count = 0;
  CHECK_THROWS_WITH_AS(options.Validate(), doctest::Contains("count"), std::invalid_argument);
}

}  // namespace ioct::sim
