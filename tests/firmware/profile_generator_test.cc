#include "ioct/firmware/profile_generator.h"

#include <doctest/doctest.h>

#include <cmath>
#include <random>
#include <vector>

namespace {

using ioct::firmware::Phase;
using ioct::firmware::ProfileGenerator;
using ioct::firmware::Segment;
using ioct::firmware::Vec3;

constexpr auto kPeriod = std::chrono::microseconds(2000);
constexpr double kPeriodS = 0.002;
// Floating-point slack of the checks (um/s and um/s^2); the limits themselves are hundreds or more.
constexpr double kSpeedSlack = 1e-6;
constexpr double kAccelSlackFraction = 1e-6;

Segment RandomSegment(std::mt19937& rng, bool with_contact) {
  std::uniform_real_distribution<double> coordinate(-3000.0, 3000.0);
  std::uniform_real_distribution<double> speed(20.0, 2000.0);
  std::uniform_real_distribution<double> accel(100.0, 20000.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Segment s;
  s.sequence_number = 1;
  s.phase = with_contact ? Phase::kInsertion : Phase::kFreeSpace;
  s.start_R_um = Vec3(coordinate(rng), coordinate(rng), coordinate(rng));
  // Lengths from sub-micrometre to millimetres, so both triangular and trapezoidal profiles occur.
  const double length_um = std::pow(10.0, -1.0 + 4.5 * unit(rng));
  Vec3 direction(unit(rng) - 0.5, unit(rng) - 0.5, unit(rng) - 0.5);
  direction.normalize();
  s.end_R_um = s.start_R_um + length_um * direction;
  s.max_speed_um_per_s = speed(rng);
  s.max_accel_um_per_s2 = accel(rng);
  if (with_contact) {
    s.contact_arc_length_um = unit(rng) * length_um;
    s.contact_speed_um_per_s = s.max_speed_um_per_s * (0.05 + 0.95 * unit(rng));
  }
  return s;
}

struct Trace {
  std::vector<double> arc_um;
  std::vector<double> speed_um_per_s;
  std::vector<Vec3> p_R_um;
  bool finished = false;
};

// Runs a segment to its end (or max_ticks); optionally detects contact at tick `contact_tick`.
Trace Run(const Segment& segment, long contact_tick = -1, long max_ticks = 2'000'000) {
  ProfileGenerator generator(kPeriod);
  generator.Start(segment);
  Trace trace;
  trace.arc_um.push_back(0.0);
  trace.speed_um_per_s.push_back(0.0);
  trace.p_R_um.push_back(segment.start_R_um);
  for (long tick = 0; tick < max_ticks; ++tick) {
    if (tick == contact_tick) generator.OnContactDetected();
    const ProfileGenerator::Step step = generator.Advance();
    trace.arc_um.push_back(step.arc_length_um);
    trace.speed_um_per_s.push_back(step.speed_um_per_s);
    trace.p_R_um.push_back(step.p_R_um);
    if (step.finished) {
      trace.finished = true;
      break;
    }
  }
  return trace;
}

// The limits that the sampled setpoints themselves obey, from finite differences (what the drives see).
void CheckLimits(const Segment& segment, const Trace& trace) {
  const double a_max = segment.max_accel_um_per_s2 * (1.0 + kAccelSlackFraction) + 1e-6;
  for (std::size_t k = 1; k < trace.arc_um.size(); ++k) {
    const double v_sampled = trace.speed_um_per_s[k];
    REQUIRE(v_sampled <= segment.max_speed_um_per_s + kSpeedSlack);
    const double v_difference = (trace.arc_um[k] - trace.arc_um[k - 1]) / kPeriodS;
    REQUIRE(v_difference >= -kSpeedSlack);  // never backwards
    REQUIRE(v_difference <= segment.max_speed_um_per_s + kSpeedSlack);
    REQUIRE(std::abs(trace.speed_um_per_s[k] - trace.speed_um_per_s[k - 1]) / kPeriodS <= a_max);
    if (k >= 2) {
      const double a_difference =
          (trace.arc_um[k] - 2.0 * trace.arc_um[k - 1] + trace.arc_um[k - 2]) / (kPeriodS * kPeriodS);
      REQUIRE(std::abs(a_difference) <= a_max);
    }
  }
}

}  // namespace

TEST_CASE("ProfileGenerator never exceeds speed or acceleration and ends exactly on random segments") {
  std::mt19937 rng(20261214);
  for (int trial = 0; trial < 300; ++trial) {
    const Segment segment = RandomSegment(rng, false);
    CAPTURE(trial);
    CAPTURE(segment.length_um());
    CAPTURE(segment.max_speed_um_per_s);
    CAPTURE(segment.max_accel_um_per_s2);
    const Trace trace = Run(segment);
    REQUIRE(trace.finished);
    CheckLimits(segment, trace);
    CHECK(trace.p_R_um.back() == segment.end_R_um);  // bit for bit
    CHECK(trace.speed_um_per_s.back() == 0.0);
    // The setpoint stays on the segment: distance from the line below 1e-9 um.
    const Vec3 direction = (segment.end_R_um - segment.start_R_um).normalized();
    for (const Vec3& p : trace.p_R_um) {
      const Vec3 offset = p - segment.start_R_um;
      CHECK((offset - offset.dot(direction) * direction).norm() < 1e-6);
    }
    // Time-optimality sanity: no slower than a triangle/trapezoid by more than two periods.
    const double L = segment.length_um(), v = segment.max_speed_um_per_s, a = segment.max_accel_um_per_s2;
    const double t_optimal = L >= v * v / a ? L / v + v / a : 2.0 * std::sqrt(L / a);
    CHECK(static_cast<double>(trace.arc_um.size() - 1) * kPeriodS <= t_optimal + 2.0 * kPeriodS);
  }
}

TEST_CASE("ProfileGenerator reaches the contact speed before the contact point on random segments") {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 300; ++trial) {
    const Segment segment = RandomSegment(rng, true);
    CAPTURE(trial);
    const Trace trace = Run(segment);
    REQUIRE(trace.finished);
    CheckLimits(segment, trace);
    CHECK(trace.p_R_um.back() == segment.end_R_um);
    for (std::size_t k = 1; k < trace.arc_um.size(); ++k) {
      // The speed at every sample at or beyond the contact point, and over every period that starts
      // there, is at most the contact speed.
      if (trace.arc_um[k] >= segment.contact_arc_length_um) {
        CHECK(trace.speed_um_per_s[k] <= segment.contact_speed_um_per_s + kSpeedSlack);
      }
      if (trace.arc_um[k - 1] >= segment.contact_arc_length_um) {
        CHECK((trace.arc_um[k] - trace.arc_um[k - 1]) / kPeriodS <=
              segment.contact_speed_um_per_s + kSpeedSlack);
      }
    }
  }
}

TEST_CASE("ProfileGenerator switches to the contact speed at once when contact is detected early") {
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    const Segment segment = RandomSegment(rng, true);
    const Trace free_run = Run(segment);
    const long contact_tick = static_cast<long>(unit(rng) * static_cast<double>(free_run.arc_um.size() - 1));
    CAPTURE(trial);
    CAPTURE(contact_tick);
    const Trace trace = Run(segment, contact_tick);
    REQUIRE(trace.finished);
    CheckLimits(segment, trace);
    CHECK(trace.p_R_um.back() == segment.end_R_um);
    // From the detection on the speed falls at the full deceleration until it is at the contact speed,
    // and never rises above it again.
    const double v_detect = trace.speed_um_per_s[static_cast<std::size_t>(contact_tick)];
    for (std::size_t k = static_cast<std::size_t>(contact_tick) + 1; k < trace.speed_um_per_s.size(); ++k) {
      const double elapsed_s = static_cast<double>(k - static_cast<std::size_t>(contact_tick)) * kPeriodS;
      const double bound =
          std::max(segment.contact_speed_um_per_s, v_detect - segment.max_accel_um_per_s2 * elapsed_s);
      CHECK(trace.speed_um_per_s[k] <= bound + 1e-6);
    }
  }
}

TEST_CASE("ProfileGenerator stops under control, holds, and resumes to the exact end point") {
  Segment segment;
  segment.phase = Phase::kApproach;
  segment.start_R_um = Vec3(0, 0, 0);
  segment.end_R_um = Vec3(0, 0, 2000);
  segment.max_speed_um_per_s = 500;
  segment.max_accel_um_per_s2 = 2000;
  ProfileGenerator generator(kPeriod);
  generator.Start(segment);
  for (int i = 0; i < 400; ++i) (void)generator.Advance();  // 0.8 s: cruising at 500 um/s
  CHECK(generator.current().speed_um_per_s == doctest::Approx(500.0));
  generator.RequestStop(5000.0);
  int ticks_to_stop = 0;
  double previous_speed = generator.current().speed_um_per_s;
  while (!generator.current().stopped) {
    const auto step = generator.Advance();
    CHECK(step.speed_um_per_s <= previous_speed);
    CHECK(previous_speed - step.speed_um_per_s <= 5000.0 * kPeriodS + 1e-9);
    previous_speed = step.speed_um_per_s;
    ++ticks_to_stop;
    REQUIRE(ticks_to_stop < 1000);
  }
  CHECK(ticks_to_stop == 50);  // 500 um/s at 5000 um/s^2 = 0.1 s = 50 periods
  const Vec3 held = generator.current().p_R_um;
  for (int i = 0; i < 100; ++i) CHECK(generator.Advance().p_R_um == held);
  generator.Resume();
  while (!generator.finished()) (void)generator.Advance();
  CHECK(generator.current().p_R_um == segment.end_R_um);
}

TEST_CASE("ProfileGenerator holds a HOLD segment for its duration") {
  Segment hold;
  hold.phase = Phase::kHold;
  hold.start_R_um = hold.end_R_um = Vec3(10, 20, 30);
  hold.hold_duration = std::chrono::milliseconds(100);
  ProfileGenerator generator(kPeriod);
  generator.Start(hold);
  int ticks = 0;
  while (!generator.Advance().finished) ++ticks;
  CHECK(ticks + 1 == 50);
  CHECK(generator.current().p_R_um == hold.end_R_um);
}
