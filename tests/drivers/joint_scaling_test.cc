#include "ioct/drivers/joint_scaling.h"

#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

using ioct::drivers::JointScaling;

TEST_CASE("JointScaling converts um to counts and back within half a count") {
  JointScaling scaling{10.0, -250.0};
  std::mt19937 random(3);
  std::uniform_real_distribution<double> position(-1e5, 1e5);
  for (int i = 0; i < 10000; ++i) {
    const double um = position(random);
    std::int32_t counts = 0;
    REQUIRE(scaling.ToCounts(um, counts));
    CHECK(std::abs(scaling.ToUm(counts) - um) <= 0.05 + 1e-9);
  }
}

TEST_CASE("JointScaling reverses direction with a negative resolution") {
  const JointScaling reversed{-4.0, 0.0};
  std::int32_t counts = 0;
  REQUIRE(reversed.ToCounts(25.0, counts));
  CHECK(counts == -100);
  CHECK(reversed.ToUm(-100) == doctest::Approx(25.0));
  CHECK(reversed.RateToCounts(100.0) == 400u);
}

TEST_CASE("JointScaling refuses non-finite positions and counts beyond int32") {
  const JointScaling scaling{1000.0, 0.0};
  std::int32_t counts = 7;
  CHECK_FALSE(scaling.ToCounts(std::numeric_limits<double>::infinity(), counts));
  CHECK_FALSE(scaling.ToCounts(std::nan(""), counts));
  CHECK_FALSE(scaling.ToCounts(3e6, counts));  // 3e9 counts
  CHECK(counts == 7);
  CHECK(scaling.RateToCounts(1e12) == std::numeric_limits<std::uint32_t>::max());
  CHECK_THROWS_AS((JointScaling{0.0, 0.0}.Validate()), std::invalid_argument);
  CHECK_THROWS_AS((JointScaling{1.0, std::nan("")}.Validate()), std::invalid_argument);
}
