#include "ioct/host/needle_line_fit.h"

#include <doctest/doctest.h>

#include <cmath>
#include <numbers>
#include <random>

namespace ioct::host {
namespace {

double HuberCost(std::span<const Eigen::Vector2d> points, double angle, double offset, double delta) {
  const Eigen::Vector2d normal(-std::sin(angle), std::cos(angle));
  double cost = 0.0;
  for (const auto& p : points) {
    const double r = std::abs(normal.dot(p) - offset);
    cost += r <= delta ? 0.5 * r * r : delta * (r - 0.5 * delta);
  }
  return cost;
}

// Brute force: the Huber cost over a grid of angles, with the best offset per angle by golden search
// (convex in the offset for a fixed angle).
double BruteForceBestCost(std::span<const Eigen::Vector2d> points, double delta, double* best_angle) {
  double best = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3600; ++a) {
    const double angle = std::numbers::pi * a / 3600.0;
    const Eigen::Vector2d normal(-std::sin(angle), std::cos(angle));
    double lo = 1e300, hi = -1e300;
    for (const auto& p : points) {
      lo = std::min(lo, normal.dot(p));
      hi = std::max(hi, normal.dot(p));
    }
    for (int step = 0; step < 80; ++step) {
      const double m1 = lo + (hi - lo) * 0.382, m2 = lo + (hi - lo) * 0.618;
      if (HuberCost(points, angle, m1, delta) < HuberCost(points, angle, m2, delta))
        hi = m2;
      else
        lo = m1;
    }
    const double cost = HuberCost(points, angle, 0.5 * (lo + hi), delta);
    if (cost < best) {
      best = cost;
      *best_angle = angle;
    }
  }
  return best;
}

double AngleBetweenLines(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return std::acos(std::min(1.0, std::abs(a.normalized().dot(b.normalized()))));
}

TEST_CASE("FitLineHuber reaches the brute-force Huber minimum on random noisy lines with outliers") {
  std::mt19937 rng(42);
  std::normal_distribution<double> noise(0.0, 4.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  for (int trial = 0; trial < 10; ++trial) {
    const double angle = std::numbers::pi * uniform(rng);
    const Eigen::Vector2d d(std::cos(angle), std::sin(angle)), n(-d.y(), d.x());
    const Eigen::Vector2d origin(1000.0 * uniform(rng), 1000.0 * uniform(rng));
    std::vector<Eigen::Vector2d> points;
    for (int k = 0; k < 200; ++k)
      points.push_back(origin + (1500.0 * uniform(rng) - 750.0) * d + noise(rng) * n);
    for (int k = 0; k < 40; ++k)
      points.push_back(origin + (1500.0 * uniform(rng) - 750.0) * d + (150.0 + 300.0 * uniform(rng)) * n);
    const HuberLineFitOptions options{.huber_threshold_um = 10.0};
    const LineFitResult fit = FitLineHuber(points, {}, options);
    REQUIRE(fit.usable());
    CHECK(fit.summary.converged);
    double brute_angle = 0.0;
    const double brute_cost = BruteForceBestCost(points, options.huber_threshold_um, &brute_angle);
    // IRLS finds the (local) Huber minimum: no worse than the grid's best, and the same line.
    CHECK(fit.summary.huber_cost <= brute_cost * (1.0 + 1e-4));
    CHECK(AngleBetweenLines(fit.line.direction, {std::cos(brute_angle), std::sin(brute_angle)}) < 2e-3);
    CHECK(AngleBetweenLines(fit.line.direction, d) < 0.01);
    CHECK(std::abs(fit.line.SignedDistanceUm(origin)) < 3.0);
    CHECK(fit.summary.inlier_count >= 195);
    CHECK(fit.summary.inlier_count <= 210);
    CHECK(fit.summary.residual_rms_um == doctest::Approx(4.0).epsilon(0.25));
  }
}

TEST_CASE("FitLineHuber rejects outliers that pull a least-squares fit away") {
  std::vector<Eigen::Vector2d> points;
  for (int k = 0; k <= 100; ++k) points.push_back({10.0 * k, 0.0});
  for (int k = 0; k < 20; ++k) points.push_back({900.0 + k, 400.0});
  const LineFitResult robust = FitLineHuber(points, {}, HuberLineFitOptions{.huber_threshold_um = 5.0});
  const LineFitResult squares =
      FitLineHuber(points, {}, HuberLineFitOptions{.huber_threshold_um = 1e6, .inlier_threshold_um = 1e6});
  REQUIRE(robust.usable());
  REQUIRE(squares.usable());
  CHECK(AngleBetweenLines(robust.line.direction, Eigen::Vector2d::UnitX()) < 0.01);
  CHECK(AngleBetweenLines(squares.line.direction, Eigen::Vector2d::UnitX()) > 0.1);
  CHECK(robust.summary.inlier_count == 101);
}

TEST_CASE("FitLineHuber fits vertical lines as well as horizontal ones and uses prior weights") {
  std::vector<Eigen::Vector2d> points;
  std::vector<double> weights;
  for (int k = 0; k < 50; ++k) {
    points.push_back({300.0, 5.0 * k});
    weights.push_back(1.0);
  }
  points.push_back({1000.0, 0.0});
  weights.push_back(0.0);  // zero weight: ignored entirely
  const LineFitResult fit = FitLineHuber(points, weights, {});
  REQUIRE(fit.usable());
  CHECK(AngleBetweenLines(fit.line.direction, Eigen::Vector2d::UnitY()) < 1e-9);
  CHECK(fit.summary.residual_rms_um < 1e-9);
  CHECK(fit.summary.point_count == 50);
}

TEST_CASE("FitLineHuber reports too few points and a degenerate cloud instead of a line") {
  const std::vector<Eigen::Vector2d> one = {{1.0, 2.0}};
  CHECK(FitLineHuber(one, {}, {}).summary.stop == LineFitStop::kTooFewPoints);
  const std::vector<Eigen::Vector2d> same = {{1.0, 2.0}, {1.0, 2.0}, {1.0, 2.0}};
  CHECK(FitLineHuber(same, {}, {}).summary.stop == LineFitStop::kDegenerate);
  CHECK_THROWS_AS(FitLineHuber(one, std::vector<double>{1.0, 2.0}, {}), std::invalid_argument);
  CHECK_THROWS_AS((HuberLineFitOptions{.huber_threshold_um = -1.0}.Validate()), std::invalid_argument);
}

TEST_CASE("SelectTopProbabilityPixels keeps the top fraction above the minimum probability") {
  cv::Mat probability(10, 20, CV_32F);
  for (int v = 0; v < 10; ++v)
    for (int u = 0; u < 20; ++u) probability.at<float>(v, u) = static_cast<float>(v * 20 + u) / 200.0f;
  std::vector<float> scratch;
  std::vector<ProbablePixel> pixels;
  SelectTopProbabilityPixels(probability, 0.05, 0.0f, &scratch, &pixels);
  REQUIRE(pixels.size() == 10);
  for (const auto& p : pixels) CHECK(p.probability >= 190.0f / 200.0f);
  SelectTopProbabilityPixels(probability, 0.5, 0.99f, &scratch, &pixels);
  CHECK(pixels.size() == 2);  // 0.99 and 0.995 only
  CHECK_THROWS_AS(SelectTopProbabilityPixels(probability, 0.0, 0.0f, &scratch, &pixels),
                  std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host
