#include "ioct/sim/ground_truth_io.h"

#include <doctest/doctest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "sim_test_scenes.h"

namespace ioct::sim {

TEST_CASE("WriteRenderOutput writes the volume, truth.json with the contract keys, surfaces and mask") {
  SceneParameters scene = RandomScene(SceneKind::kTissue, 5, testing::SmallGeometry());
  scene.imaging.lost_bscan_fraction = 0.1;
  host::Volume volume;
  GroundTruth truth;
  RenderVolume(scene, &volume, &truth);
  const auto dir = std::filesystem::temp_directory_path() / ("ioct_sim_truth_" + std::to_string(getpid()));
  const WriteStatus status = WriteRenderOutput(dir.string(), volume, truth, host::NrrdEncoding::kGzip);
  REQUIRE_MESSAGE(status.ok, status.message);

  std::ifstream in(dir / "truth.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  for (const char* key : {"tip_voxel", "theta_z_rad", "theta_y_rad", "lost_bscans", "spacing_um", "tip_um",
                          "surfaces_file", "needle_mask_file", "scene"}) {
    CHECK_MESSAGE(j.contains(key), key);
  }
  CHECK(j["tip_voxel"].size() == 3);
  CHECK(j["tip_voxel"][2].get<double>() == doctest::Approx(truth.tip_voxel.k));
  CHECK(j["lost_bscans"].get<std::vector<int>>() == truth.lost_bscans);
  CHECK(j["spacing_um"][1].get<double>() == 125.0);
  CHECK(j["tip_um"]["z_optical_um"].get<double>() == doctest::Approx(truth.tip_optical_depth_um));

  host::Volume read;
  const host::FileStatus nrrd = host::ReadNrrd((dir / "volume.nrrd").string(), &read);
  REQUIRE_MESSAGE(nrrd.ok(), nrrd.message());
  CHECK(read.LostBScans() == truth.lost_bscans);
  CHECK(std::equal(read.bytes().begin(), read.bytes().end(), volume.bytes().begin()));

  GroundTruth maps;
  maps.scene = scene;
  const WriteStatus surfaces = ReadSurfaceMaps((dir / "surfaces.nrrd").string(), &maps);
  REQUIRE_MESSAGE(surfaces.ok, surfaces.message);
  CHECK(maps.At(maps.ilm_k, 17, 3) == truth.At(truth.ilm_k, 17, 3));
  CHECK(maps.At(maps.bruch_k, 150, 19) == truth.At(truth.bruch_k, 150, 19));

  const cv::Mat mask = cv::imread((dir / "needle_mask.png").string(), cv::IMREAD_UNCHANGED);
  REQUIRE(mask.rows == 20);
  REQUIRE(mask.cols == 200);
  int agree = 0;
  for (int row = 0; row < 20; ++row) {
    for (int column = 0; column < 200; ++column)
      agree += (mask.at<std::uint8_t>(row, column) == 255) == truth.NeedleAt(column, row);
  }
  CHECK(agree == 20 * 200);
  std::filesystem::remove_all(dir);
}

}  // namespace ioct::sim
