#include "ioct/host/service/operator_images.h"

#include <doctest/doctest.h>

#include <opencv2/imgcodecs.hpp>
#include <vector>

namespace ioct::host::service {
namespace {

// A snapshot with a 200 x 20 projection (values = column index, so that downsampling is checkable) and a
// 100-column x 50-row virtual B-scan along +X from (10, 20) um.
ImageSnapshot MakeSnapshot() {
  ImageSnapshot snapshot;
  snapshot.volume_id = 7;
  snapshot.full_scale = 255.0;
  snapshot.projection = cv::Mat(20, 200, CV_32F);
  for (int r = 0; r < 20; ++r)
    for (int c = 0; c < 200; ++c) snapshot.projection.at<float>(r, c) = static_cast<float>(c);
  snapshot.projection_spacing_x_um = 2.5;
  snapshot.projection_spacing_y_um = 25.0;
  snapshot.bscan = cv::Mat(50, 100, CV_32F, cv::Scalar(300.0f));  // above full scale: shown as 255
  snapshot.bscan_start_xy_um = {10.0, 20.0};
  snapshot.bscan_direction_xy = {1.0, 0.0};
  snapshot.bscan_column_pitch_um = 2.0;
  snapshot.bscan_row_pitch_um = 3.3;
  return snapshot;
}

ioct::v1::ImageRequest Request(ioct::v1::ImageKind kind, std::uint32_t max_width_px,
                               ioct::v1::ImageEncoding encoding) {
  ioct::v1::ImageRequest request;
  request.set_kind(kind);
  request.set_max_width_px(max_width_px);
  request.set_encoding(encoding);
  return request;
}

TEST_CASE("MakeOperatorImage serves the projection at full size as raw bytes") {
  ioct::v1::Image image;
  std::string why;
  REQUIRE(MakeOperatorImage(
      MakeSnapshot(), Request(ioct::v1::IMAGE_KIND_AXIAL_PROJECTION, 0, ioct::v1::IMAGE_ENCODING_UNSPECIFIED),
      &image, &why));
  CHECK(image.volume_id() == 7);
  CHECK(image.width_px() == 200);
  CHECK(image.height_px() == 20);
  CHECK(image.encoding() == ioct::v1::IMAGE_ENCODING_U8_RAW);
  REQUIRE(image.data().size() == 200u * 20u);
  CHECK(static_cast<std::uint8_t>(image.data()[5]) == 5);
  CHECK(static_cast<std::uint8_t>(image.data()[199 + 200]) == 199);
  CHECK(image.spacing_x_um() == doctest::Approx(2.5));
  CHECK(image.spacing_y_um() == doctest::Approx(25.0));
}

TEST_CASE("MakeOperatorImage downsamples to the requested width and scales the pixel pitch") {
  ioct::v1::Image image;
  std::string why;
  REQUIRE(MakeOperatorImage(
      MakeSnapshot(), Request(ioct::v1::IMAGE_KIND_AXIAL_PROJECTION, 50, ioct::v1::IMAGE_ENCODING_U8_RAW),
      &image, &why));
  CHECK(image.width_px() == 50);
  CHECK(image.height_px() == 5);  // the same factor of 4
  CHECK(image.spacing_x_um() == doctest::Approx(10.0));
  CHECK(image.spacing_y_um() == doctest::Approx(100.0));
  REQUIRE(image.data().size() == 250u);
  // Area average of columns 4..7 = 5.5, rounded to 5 or 6.
  const int averaged = static_cast<std::uint8_t>(image.data()[1]);
  CHECK(averaged >= 5);
  CHECK(averaged <= 6);
  // A width above the image's own: full size.
  REQUIRE(MakeOperatorImage(
      MakeSnapshot(), Request(ioct::v1::IMAGE_KIND_AXIAL_PROJECTION, 1000, ioct::v1::IMAGE_ENCODING_U8_RAW),
      &image, &why));
  CHECK(image.width_px() == 200);
}

TEST_CASE("MakeOperatorImage encodes PNG that decodes to the raw image, and clips above full scale") {
  ioct::v1::Image png;
  ioct::v1::Image raw;
  std::string why;
  const ImageSnapshot snapshot = MakeSnapshot();
  REQUIRE(MakeOperatorImage(
      snapshot, Request(ioct::v1::IMAGE_KIND_VIRTUAL_BSCAN, 40, ioct::v1::IMAGE_ENCODING_PNG), &png, &why));
  REQUIRE(MakeOperatorImage(snapshot,
                            Request(ioct::v1::IMAGE_KIND_VIRTUAL_BSCAN, 40, ioct::v1::IMAGE_ENCODING_U8_RAW),
                            &raw, &why));
  CHECK(png.encoding() == ioct::v1::IMAGE_ENCODING_PNG);
  const std::vector<std::uint8_t> bytes(png.data().begin(), png.data().end());
  const cv::Mat decoded = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  REQUIRE(decoded.type() == CV_8U);
  CHECK(decoded.cols == 40);
  CHECK(decoded.rows == 20);
  CHECK(raw.data().size() == 800u);
  CHECK(cv::countNonZero(decoded != 255) == 0);
  CHECK(static_cast<std::uint8_t>(raw.data()[0]) == 255);
  CHECK(png.line_start_v_um().x_um() == doctest::Approx(10.0));
  CHECK(png.line_direction_v().x_um() == doctest::Approx(1.0));
  CHECK(png.spacing_x_um() == doctest::Approx(5.0));
}

TEST_CASE("MakeOperatorImage says why it has no image") {
  ioct::v1::Image image;
  std::string why;
  CHECK_FALSE(MakeOperatorImage(
      ImageSnapshot{}, Request(ioct::v1::IMAGE_KIND_AXIAL_PROJECTION, 0, ioct::v1::IMAGE_ENCODING_PNG),
      &image, &why));
  CHECK(why == "no volume has been processed yet");
  ImageSnapshot no_line = MakeSnapshot();
  no_line.bscan.release();
  CHECK_FALSE(MakeOperatorImage(
      no_line, Request(ioct::v1::IMAGE_KIND_VIRTUAL_BSCAN, 0, ioct::v1::IMAGE_ENCODING_PNG), &image, &why));
  CHECK(why.find("no needle line") != std::string::npos);
  CHECK_FALSE(MakeOperatorImage(MakeSnapshot(),
                                Request(ioct::v1::IMAGE_KIND_UNSPECIFIED, 0, ioct::v1::IMAGE_ENCODING_PNG),
                                &image, &why));
  CHECK(why.find("unknown image kind 0") != std::string::npos);
  CHECK_FALSE(MakeOperatorImage(
      MakeSnapshot(), Request(ioct::v1::IMAGE_KIND_AXIAL_PROJECTION, 5000, ioct::v1::IMAGE_ENCODING_PNG),
      &image, &why));
  CHECK(why.find("above the limit of 4096") != std::string::npos);
}

TEST_CASE("VolumePointFromBScanPixel maps a shown pixel back to V through the downsampling") {
  const ImageSnapshot snapshot = MakeSnapshot();
  ioct::v1::BScanPixel pixel;
  pixel.set_volume_id(7);
  pixel.set_image_width_px(100);
  pixel.set_image_height_px(50);
  pixel.set_column_px(10.0);
  pixel.set_row_px(4.0);
  Eigen::Vector3d p_V_um;
  std::string why;
  REQUIRE(VolumePointFromBScanPixel(snapshot, pixel, &p_V_um, &why));
  CHECK(p_V_um.x() == doctest::Approx(10.0 + 10.0 * 2.0));
  CHECK(p_V_um.y() == doctest::Approx(20.0));
  CHECK(p_V_um.z() == doctest::Approx(4.0 * 3.3));
  // Shown at half size: pixel 5 covers full-size columns 10 and 11, its centre at 10.5.
  pixel.set_image_width_px(50);
  pixel.set_image_height_px(25);
  pixel.set_column_px(5.0);
  pixel.set_row_px(2.0);
  REQUIRE(VolumePointFromBScanPixel(snapshot, pixel, &p_V_um, &why));
  CHECK(p_V_um.x() == doctest::Approx(10.0 + 10.5 * 2.0));
  CHECK(p_V_um.z() == doctest::Approx(4.5 * 3.3));

  pixel.set_image_height_px(30);  // not a size this B-scan is shown at
  CHECK_FALSE(VolumePointFromBScanPixel(snapshot, pixel, &p_V_um, &why));
  CHECK(why.find("is not one this volume's B-scan") != std::string::npos);
  pixel.set_image_height_px(25);
  pixel.set_column_px(60.0);
  CHECK_FALSE(VolumePointFromBScanPixel(snapshot, pixel, &p_V_um, &why));
  CHECK(why.find("outside the 50 x 25 px image") != std::string::npos);
  pixel.set_column_px(5.0);
  pixel.set_volume_id(6);
  CHECK_FALSE(VolumePointFromBScanPixel(snapshot, pixel, &p_V_um, &why));
  CHECK(why.find("of volume 6, the latest volume is 7") != std::string::npos);
}

}  // namespace
}  // namespace ioct::host::service
