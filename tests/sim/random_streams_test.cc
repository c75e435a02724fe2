#include "ioct/sim/random_streams.h"

#include <doctest/doctest.h>

#include <set>

namespace ioct::sim {

TEST_CASE("Xoshiro256 streams repeat for the same key and differ across seed, effect and index") {
  Xoshiro256 a(42, RandomEffect::kSpeckle, 3);
  Xoshiro256 b(42, RandomEffect::kSpeckle, 3);
  for (int n = 0; n < 100; ++n) CHECK(a.Next() == b.Next());
  std::set<std::uint64_t> firsts;
  for (std::uint64_t seed : {1ull, 2ull}) {
    for (RandomEffect effect : {RandomEffect::kSpeckle, RandomEffect::kNoise}) {
      for (std::uint64_t index : {0ull, 1ull}) firsts.insert(Xoshiro256(seed, effect, index).Next());
    }
  }
  CHECK(firsts.size() == 8);
}

TEST_CASE("Xoshiro256 uniform and normal draws have the expected mean and variance") {
  Xoshiro256 random(5, RandomEffect::kScene, 0);
  double sum = 0.0, normal_sum = 0.0, normal_square = 0.0;
  const int count = 200000;
  for (int n = 0; n < count; ++n) {
    const double u = random.Uniform();
    CHECK_UNARY(u >= 0.0);
    CHECK_UNARY(u < 1.0);
    sum += u;
    const double g = random.Normal();
    normal_sum += g;
    normal_square += g * g;
  }
  CHECK(sum / count == doctest::Approx(0.5).epsilon(0.01));
  CHECK(normal_sum / count == doctest::Approx(0.0).epsilon(0.01));
  CHECK(normal_square / count == doctest::Approx(1.0).epsilon(0.02));
}

}  // namespace ioct::sim
