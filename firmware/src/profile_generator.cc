#include "ioct/firmware/profile_generator.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "ioct/proto/check.h"

namespace ioct::firmware {

void ArcProfile::Reset(double arc_um, double speed_um_per_s) {
  piece_count_ = 0;
  start_arc_um_ = arc_um;
  start_speed_um_per_s_ = std::max(0.0, speed_um_per_s);
  cursor_time_s_ = 0.0;
  cursor_arc_um_ = arc_um;
  cursor_speed_um_per_s_ = start_speed_um_per_s_;
}

void ArcProfile::Add(double duration_s, double accel_um_per_s2) {
  if (!(duration_s > 0.0)) return;  // zero-length (or rounding-negative) pieces are dropped
  IOCT_CHECK(piece_count_ < kMaxPieces, "profile needs more than " + std::to_string(kMaxPieces) + " pieces");
  ProfilePiece& piece = pieces_[piece_count_++];
  piece.start_time_s = cursor_time_s_;
  piece.duration_s = duration_s;
  piece.start_arc_um = cursor_arc_um_;
  piece.start_speed_um_per_s = cursor_speed_um_per_s_;
  piece.accel_um_per_s2 = accel_um_per_s2;
  cursor_time_s_ += duration_s;
  cursor_arc_um_ += cursor_speed_um_per_s_ * duration_s + 0.5 * accel_um_per_s2 * duration_s * duration_s;
  cursor_speed_um_per_s_ = std::max(0.0, cursor_speed_um_per_s_ + accel_um_per_s2 * duration_s);
}

// One block: from `v_s` to `v_e` over `distance` with the speed capped at `cap` and |a| <= `a`.
// Returns the speed actually reached at the end (lower than v_e when the distance is too short to
// accelerate to it; higher only if the distance is too short to brake, which the callers' preconditions
// exclude for the final block).
double ArcProfile::Block(double v_s, double v_e, double distance, double cap, double a) {
  if (!(distance > 0.0)) return v_s;
  v_e = std::min(v_e, cap);
  const double v_s2 = v_s * v_s;
  const double v_e2 = v_e * v_e;
  if (v_s > cap) {
    const double brake_um = (v_s2 - v_e2) / (2.0 * a);
    if (brake_um >= distance) {
      const double v_end = std::sqrt(std::max(0.0, v_s2 - 2.0 * a * distance));
      Add((v_s - v_end) / a, -a);
      return v_end;
    }
    const double down_to_cap_um = (v_s2 - cap * cap) / (2.0 * a);
    const double cap_to_end_um = (cap * cap - v_e2) / (2.0 * a);
    Add((v_s - cap) / a, -a);
    Add((distance - down_to_cap_um - cap_to_end_um) / cap, 0.0);
    Add((cap - v_e) / a, -a);
    return v_e;
  }
  const double v_reach = std::sqrt(v_s2 + 2.0 * a * distance);
  if (v_e >= v_reach) {
    Add((v_reach - v_s) / a, a);
    return v_reach;
  }
  if (v_s > v_e && (v_s2 - v_e2) / (2.0 * a) >= distance) {
    const double v_end = std::sqrt(std::max(0.0, v_s2 - 2.0 * a * distance));
    Add((v_s - v_end) / a, -a);
    return v_end;
  }
  const double v_peak = std::min(cap, std::sqrt((2.0 * a * distance + v_s2 + v_e2) / 2.0));
  const double up_um = (v_peak * v_peak - v_s2) / (2.0 * a);
  const double down_um = (v_peak * v_peak - v_e2) / (2.0 * a);
  Add((v_peak - v_s) / a, a);
  if (v_peak > 0.0) Add(std::max(0.0, distance - up_um - down_um) / v_peak, 0.0);
  Add((v_peak - v_e) / a, -a);
  return v_e;
}

void ArcProfile::Plan(double arc_um, double speed_um_per_s, const ArcLimits& limits) {
  Reset(arc_um, speed_um_per_s);
  const double a = limits.max_accel_um_per_s2;
  const double v = start_speed_um_per_s_;
  const bool contact_ahead =
      !limits.contact_active && limits.contact_arc_um >= 0.0 && arc_um < limits.contact_arc_um;
  if (contact_ahead) {
    const double contact_arc = std::min(limits.contact_arc_um, limits.length_um);
    // Arrive at the contact point no faster than the contact speed, and no faster than allows stopping
    // in what is left of the segment after it.
    const double v_arrive =
        std::min(limits.contact_speed_um_per_s, std::sqrt(2.0 * a * (limits.length_um - contact_arc)));
    const double v_contact = Block(v, v_arrive, contact_arc - arc_um, limits.max_speed_um_per_s, a);
    // Continue from the exact cursor (rounding) at the contact cap.
    Block(v_contact, 0.0, limits.length_um - cursor_arc_um_, limits.contact_speed_um_per_s, a);
  } else {
    const bool contact_cap =
        limits.contact_active || (limits.contact_arc_um >= 0.0 && arc_um >= limits.contact_arc_um);
    Block(v, 0.0, limits.length_um - arc_um,
          contact_cap ? limits.contact_speed_um_per_s : limits.max_speed_um_per_s, a);
  }
  duration_s_ = cursor_time_s_;
  end_arc_um_ = limits.length_um;
}

void ArcProfile::PlanStop(double arc_um, double speed_um_per_s, double decel_um_per_s2) {
  Reset(arc_um, speed_um_per_s);
  Add(start_speed_um_per_s_ / decel_um_per_s2, -decel_um_per_s2);
  duration_s_ = cursor_time_s_;
  end_arc_um_ = cursor_arc_um_;
}

ArcProfile::Sample ArcProfile::At(double time_s) const {
  if (time_s >= duration_s_ || piece_count_ == 0) return {end_arc_um_, 0.0, 0.0};
  if (time_s <= 0.0) return {start_arc_um_, start_speed_um_per_s_, 0.0};
  int index = 0;
  while (index + 1 < piece_count_ && time_s >= pieces_[index + 1].start_time_s) ++index;
  const ProfilePiece& piece = pieces_[index];
  const double tau = time_s - piece.start_time_s;
  Sample sample;
  sample.speed_um_per_s = std::max(0.0, piece.start_speed_um_per_s + piece.accel_um_per_s2 * tau);
  sample.arc_um =
      piece.start_arc_um + piece.start_speed_um_per_s * tau + 0.5 * piece.accel_um_per_s2 * tau * tau;
  sample.arc_um = std::clamp(sample.arc_um, start_arc_um_, end_arc_um_);
  sample.accel_um_per_s2 = piece.accel_um_per_s2;
  return sample;
}

ProfileGenerator::ProfileGenerator(std::chrono::nanoseconds period)
    : period_s_(std::chrono::duration<double>(period).count()) {
  IOCT_CHECK(period.count() > 0, "period_ns = " + std::to_string(period.count()));
}

void ProfileGenerator::Start(const Segment& segment) {
  segment_ = segment;
  const double length_um = segment.length_um();
  direction_R_ = length_um > 0.0 ? Vec3((segment.end_R_um - segment.start_R_um) / length_um) : Vec3::Zero();
  limits_ = ArcLimits{.length_um = length_um,
                      .max_speed_um_per_s = segment.max_speed_um_per_s,
                      .max_accel_um_per_s2 = segment.max_accel_um_per_s2,
                      .contact_arc_um = segment.expects_contact() ? segment.contact_arc_length_um : -1.0,
                      .contact_speed_um_per_s = segment.contact_speed_um_per_s,
                      .contact_active = false};
  active_ = true;
  finished_ = false;
  stopping_ = false;
  hold_ticks_ = 0;
  current_ = Step{};
  current_.p_R_um = segment.start_R_um;
  if (segment.phase != Phase::kHold && length_um > 0.0) {
    profile_.Plan(0.0, 0.0, limits_);
    ticks_since_plan_ = 0;
  }
}

void ProfileGenerator::Replan() {
  if (segment_.phase == Phase::kHold || finished_) return;
  if (stopping_) return;  // the stop profile stays; Resume() replans with the new cap
  profile_.Plan(current_.arc_length_um, current_.speed_um_per_s, limits_);
  ticks_since_plan_ = 0;
}

void ProfileGenerator::OnContactDetected() {
  if (!active_ || !segment_.expects_contact() || limits_.contact_active) return;
  limits_.contact_active = true;
  Replan();
}

void ProfileGenerator::RequestStop(double decel_um_per_s2) {
  if (!active_ || finished_ || stopping_) return;
  stopping_ = true;
  if (segment_.phase == Phase::kHold || limits_.length_um <= 0.0) return;
  const double decel = std::max(decel_um_per_s2, segment_.max_accel_um_per_s2);
  profile_.PlanStop(current_.arc_length_um, current_.speed_um_per_s, decel);
  ticks_since_plan_ = 0;
}

void ProfileGenerator::Resume() {
  if (!active_ || finished_ || !stopping_ || !current_.stopped) return;
  stopping_ = false;
  current_.stopped = false;
  Replan();
}

ProfileGenerator::Step ProfileGenerator::Advance() {
  if (!active_ || finished_) return current_;
  if (segment_.phase == Phase::kHold || limits_.length_um <= 0.0) {
    if (stopping_) {
      current_.stopped = true;
      return current_;
    }
    ++hold_ticks_;
    const double held_s = static_cast<double>(hold_ticks_) * period_s_;
    if (segment_.phase != Phase::kHold ||
        held_s >= std::chrono::duration<double>(segment_.hold_duration).count()) {
      finished_ = true;
      current_.finished = true;
      current_.p_R_um = segment_.end_R_um;
    }
    return current_;
  }
  ++ticks_since_plan_;
  const double time_s = static_cast<double>(ticks_since_plan_) * period_s_;
  const ArcProfile::Sample sample = profile_.At(time_s);
  current_.arc_length_um = sample.arc_um;
  current_.speed_um_per_s = sample.speed_um_per_s;
  current_.accel_um_per_s2 = sample.accel_um_per_s2;
  if (!limits_.contact_active && limits_.contact_arc_um >= 0.0 && sample.arc_um >= limits_.contact_arc_um) {
    limits_.contact_active = true;  // the contact point is passed: the contact cap holds from here on
  }
  const bool done = time_s >= profile_.duration_s();
  if (stopping_) {
    current_.stopped = done;
    current_.p_R_um = segment_.start_R_um + sample.arc_um * direction_R_;
  } else if (done) {
    finished_ = true;
    current_.finished = true;
    current_.arc_length_um = limits_.length_um;
    current_.p_R_um = segment_.end_R_um;  // exactly the end point
  } else {
    current_.p_R_um = segment_.start_R_um + sample.arc_um * direction_R_;
  }
  return current_;
}

}  // namespace ioct::firmware
