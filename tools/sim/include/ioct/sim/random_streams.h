#pragma once
/// @file Deterministic random streams for the simulator: xoshiro256++ (Blackman and Vigna, "Scrambled
/// linear pseudorandom number generators", 2018) seeded through splitmix64. Each physical effect draws
/// from its own stream keyed by (seed, effect, index), index usually the B-scan j, so a volume does not
/// depend on how many threads render it nor on which other effects are switched on.

#include <cmath>
#include <cstdint>

namespace ioct::sim {

/// The effects that draw random numbers; each has its own stream.
enum class RandomEffect : std::uint64_t {
  kScene = 1,        ///< RandomScene: geometry, layers, needle pose
  kSpeckle = 2,      ///< speckle field of one B-scan
  kNoise = 3,        ///< additive noise floor of one B-scan
  kLostBScans = 4,   ///< which B-scans are lost
  kAxialMotion = 5,  ///< axial motion between B-scans
  kDataset = 6,      ///< dataset sample seeds
};

/// splitmix64 step (Steele, Lea, Flood 2014): the recommended seeder of xoshiro.
inline std::uint64_t SplitMix64(std::uint64_t* state) {
  std::uint64_t z = (*state += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

/// xoshiro256++: fast, 256-bit state, passes BigCrush. Not thread-safe; one per thread and stream.
class Xoshiro256 {
 public:
  /// A stream for (seed, effect, index): the three are mixed through splitmix64 so nearby keys give
  /// unrelated streams.
  Xoshiro256(std::uint64_t seed, RandomEffect effect, std::uint64_t index) {
    std::uint64_t mix = seed;
    mix = SplitMix64(&mix) ^ (static_cast<std::uint64_t>(effect) * 0xd1b54a32d192ed03ull);
    mix = SplitMix64(&mix) ^ (index * 0x8cb92ba72f3d8dd7ull);
    for (auto& word : state_) word = SplitMix64(&mix);
  }

  /// Next 64 random bits.
  std::uint64_t Next() {
    const std::uint64_t result = Rotl(state_[0] + state_[3], 23) + state_[0];
    const std::uint64_t t = state_[1] << 17;
    state_[2] ^= state_[0];
    state_[3] ^= state_[1];
    state_[1] ^= state_[2];
    state_[0] ^= state_[3];
    state_[2] ^= t;
    state_[3] = Rotl(state_[3], 45);
    return result;
  }
  /// Uniform in [0, 1).
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  /// Uniform in [low, high).
  double Uniform(double low, double high) { return low + (high - low) * Uniform(); }
  /// Standard normal (Box-Muller; not used per voxel).
  double Normal() {
    const double u1 = 1.0 - Uniform();
    const double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
  /// Uniform integer in [0, count); count >= 1.
  std::uint64_t Below(std::uint64_t count) { return static_cast<std::uint64_t>(Uniform() * count) % count; }

 private:
  static std::uint64_t Rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t state_[4];
};

}  // namespace ioct::sim
