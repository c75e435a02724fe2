#include "ioct/host/bscan_needle_tip.h"

#include <doctest/doctest.h>

#include <cmath>
#include <random>
#include <stdexcept>

namespace ioct::host {
namespace {

// Brute-force reference: two set pixels are connected when a chain of 8-neighbours joins them; labels
// agree with it when every pair of set pixels shares a label exactly when they are connected.
bool SameComponentBruteForce(const cv::Mat& map, float threshold, int a, int b) {
  const int cols = map.cols;
  std::vector<int> reached(static_cast<std::size_t>(map.total()), 0);
  reached[static_cast<std::size_t>(a)] = 1;
  for (bool grew = true; grew;) {
    grew = false;
    for (int n = 0; n < static_cast<int>(map.total()); ++n) {
      if (reached[static_cast<std::size_t>(n)] || map.at<float>(n / cols, n % cols) < threshold) continue;
      for (int m = 0; m < static_cast<int>(map.total()) && !reached[static_cast<std::size_t>(n)]; ++m) {
        if (reached[static_cast<std::size_t>(m)] && std::abs(m / cols - n / cols) <= 1 &&
            std::abs(m % cols - n % cols) <= 1) {
          reached[static_cast<std::size_t>(n)] = 1;
          grew = true;
        }
      }
    }
  }
  return reached[static_cast<std::size_t>(b)] != 0;
}

TEST_CASE("ConnectedComponents agrees with a brute-force 8-connectivity reference on random maps") {
  std::mt19937 random(7);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  std::vector<int> labels, stack;
  for (int trial = 0; trial < 5; ++trial) {
    cv::Mat map(9, 11, CV_32F);
    for (int r = 0; r < map.rows; ++r)
      for (int c = 0; c < map.cols; ++c) map.at<float>(r, c) = uniform(random);
    const int count = ConnectedComponents(map, 0.6f, &labels, &stack);
    CHECK(count >= 1);
    for (int a = 0; a < static_cast<int>(map.total()); ++a) {
      const bool set_a = map.at<float>(a / map.cols, a % map.cols) >= 0.6f;
      CHECK((labels[static_cast<std::size_t>(a)] >= 0) == set_a);
      if (!set_a) continue;
      CHECK(labels[static_cast<std::size_t>(a)] < count);
      for (int b = a + 1; b < static_cast<int>(map.total()); b += 7) {
        if (map.at<float>(b / map.cols, b % map.cols) < 0.6f) continue;
        CHECK((labels[static_cast<std::size_t>(a)] == labels[static_cast<std::size_t>(b)]) ==
              SameComponentBruteForce(map, 0.6f, a, b));
      }
    }
  }
  CHECK_THROWS_AS(ConnectedComponents(cv::Mat(3, 3, CV_8U), 0.5f, &labels, &stack), std::invalid_argument);
}

// A virtual B-scan with a bright straight band (the needle's top surface) from s = 0 to s = end_um along
// the axis z = z0 + slope * s, background 20, needle 200, plus seeded noise.
VirtualBScan BandBScan(double end_um, double z0_um, double slope, double noise) {
  VirtualBScan bscan;
  bscan.column_pitch_um = 2.5;
  bscan.row_pitch_um = 3.3;
  const int columns = 400, rows = 300;
  bscan.image.create(rows, columns, CV_32F);
  bscan.column_valid.assign(columns, 1);
  bscan.column_bscan_span_um.assign(columns, 25.0f);
  std::mt19937 random(3);
  std::normal_distribution<float> gaussian(0.0f, static_cast<float>(noise));
  for (int c = 0; c < columns; ++c) {
    const double s = c * bscan.column_pitch_um;
    for (int r = 0; r < rows; ++r) {
      const double z = r * bscan.row_pitch_um;
      const bool on_band = s <= end_um && std::abs(z - (z0_um + slope * s)) <= 5.0;
      bscan.image.at<float>(r, c) = (on_band ? 200.0f : 20.0f) + gaussian(random);
    }
  }
  return bscan;
}

TEST_CASE("RefineTipAlongRidge finds the end of a bright band from a tip estimate behind it") {
  const double slope = 0.3, z0 = 300.0;
  const Eigen::Vector2d direction = Eigen::Vector2d(1.0, slope).normalized();
  std::vector<float> scratch;
  for (double end_um : {500.0, 612.0, 733.7}) {
    CAPTURE(end_um);
    const VirtualBScan bscan = BandBScan(end_um, z0, slope, 15.0);
    const double s_guess = end_um - 60.0;  // the network's tip, 60 um short
    const RidgeTip tip = RefineTipAlongRidge(bscan, {s_guess, z0 + slope * s_guess}, direction, {}, &scratch);
    REQUIRE(tip.refined);
    CHECK(std::abs(tip.tip_sz_um.x() - end_um) < 4.0);                 // within ~1.5 columns
    CHECK(std::abs(tip.tip_sz_um.y() - (z0 + slope * end_um)) < 5.0);  // on the band
    CHECK(tip.needle_level > tip.background_level + 100.0);
  }
}

TEST_CASE("RefineTipAlongRidge leaves the tip alone without contrast or outside the B-scan") {
  const Eigen::Vector2d direction(1.0, 0.0);
  std::vector<float> scratch;
  VirtualBScan flat = BandBScan(-1.0, 300.0, 0.0, 0.0);  // no band at all: uniform background
  const RidgeTip none = RefineTipAlongRidge(flat, {400.0, 300.0}, direction, {}, &scratch);
  CHECK_FALSE(none.refined);
  CHECK(none.tip_sz_um == Eigen::Vector2d(400.0, 300.0));
  const VirtualBScan band = BandBScan(500.0, 300.0, 0.0, 5.0);
  CHECK_FALSE(RefineTipAlongRidge(band, {5000.0, 300.0}, direction, {}, &scratch).refined);
  CHECK_FALSE(RefineTipAlongRidge(band, {400.0, 300.0}, Eigen::Vector2d(0.0, 1.0), {}, &scratch).refined);
  CHECK_THROWS_AS(RidgeTipOptions{.level = 1.0}.Validate(), std::invalid_argument);
  CHECK_THROWS_AS(RidgeTipOptions{.smoothing_um = -1.0}.Validate(), std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host
