#include "ioct/firmware/tick_statistics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

namespace ioct::firmware {

DurationHistogram::DurationHistogram() : bins_(std::make_unique<std::array<std::uint32_t, kBins + 1>>()) {
  Reset();
}

void DurationHistogram::Reset() {
  bins_->fill(0);
  count_ = 0;
  max_ = std::chrono::nanoseconds(0);
}

void DurationHistogram::Record(std::chrono::nanoseconds duration) {
  const std::int64_t ns = std::max<std::int64_t>(0, duration.count());
  const std::size_t bin = std::min<std::size_t>(static_cast<std::size_t>(ns / 1000), kBins);
  ++(*bins_)[bin];
  ++count_;
  if (std::chrono::nanoseconds(ns) > max_) max_ = std::chrono::nanoseconds(ns);
}

std::chrono::nanoseconds DurationHistogram::Percentile(double fraction) const {
  if (count_ == 0) return std::chrono::nanoseconds(0);
  const auto rank =
      static_cast<std::uint64_t>(std::ceil(std::clamp(fraction, 0.0, 1.0) * static_cast<double>(count_)));
  std::uint64_t seen = 0;
  for (std::size_t bin = 0; bin <= kBins; ++bin) {
    seen += (*bins_)[bin];
    if (seen >= std::max<std::uint64_t>(rank, 1)) {
      if (bin == kBins) return max_;
      return std::min(max_, std::chrono::nanoseconds(static_cast<std::int64_t>(bin + 1) * 1000));
    }
  }
  return max_;
}

TimingSummary Summarise(const DurationHistogram& histogram) {
  auto us = [](std::chrono::nanoseconds d) { return static_cast<double>(d.count()) / 1000.0; };
  return {histogram.count(), us(histogram.Percentile(0.5)), us(histogram.Percentile(0.99)),
          us(histogram.Percentile(0.999)), us(histogram.max())};
}

std::string TickStatistics::ToJson(std::chrono::microseconds period) const {
  auto series = [](const DurationHistogram& h) {
    const TimingSummary s = Summarise(h);
    return nlohmann::json{{"samples", s.samples},
                          {"p50", s.p50_us},
                          {"p99", s.p99_us},
                          {"p99_9", s.p999_us},
                          {"max", s.max_us}};
  };
  nlohmann::json out{{"period_us", period.count()},
                     {"compute_us", series(compute)},
                     {"wakeup_latency_us", series(wakeup_latency)},
                     {"period_jitter_us", series(period_jitter)},
                     {"overruns", overruns}};
  return out.dump(2);
}

std::string TickStatistics::ToText() const {
  const TimingSummary c = Summarise(compute);
  const TimingSummary w = Summarise(wakeup_latency);
  const TimingSummary j = Summarise(period_jitter);
  char line[512];
  std::snprintf(line, sizeof line,
                "ticks %llu, overruns %llu | compute us p50 %.1f p99 %.1f p99.9 %.1f max %.1f | "
                "wake-up latency us p50 %.1f p99 %.1f p99.9 %.1f max %.1f | "
                "period jitter us p50 %.1f p99 %.1f p99.9 %.1f max %.1f",
                static_cast<unsigned long long>(c.samples), static_cast<unsigned long long>(overruns),
                c.p50_us, c.p99_us, c.p999_us, c.max_us, w.p50_us, w.p99_us, w.p999_us, w.max_us, j.p50_us,
                j.p99_us, j.p999_us, j.max_us);
  return line;
}

}  // namespace ioct::firmware
