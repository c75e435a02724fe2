#pragma once
/// @file TickStatistics: the timing of the cyclic path, recorded without allocating (a fixed histogram
/// with 1 us bins up to 100 ms, plus the exact maximum), summarised as p50 / p99 / p99.9 / max.
/// Three series: tick compute time (start to end of Tick), wake-up latency (tick start minus its
/// absolute deadline) and period jitter (|start-to-start interval minus the period|).

#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

namespace ioct::firmware {

/// A histogram of durations in 1 us bins, [0, kBins) us, plus an overflow bin and the exact maximum.
/// Record() is O(1) and never allocates. Not thread-safe: one writer; read it after the writer stopped
/// or accept a slightly torn summary.
class DurationHistogram {
 public:
  static constexpr std::size_t kBins = 100'000;
  DurationHistogram();
  void Record(std::chrono::nanoseconds duration);
  std::uint64_t count() const { return count_; }
  std::chrono::nanoseconds max() const { return max_; }
  /// The duration below which `fraction` (0..1) of the samples lie, at 1 us resolution (upper bin
  /// edge); the maximum for samples in the overflow bin. Zero when empty.
  std::chrono::nanoseconds Percentile(double fraction) const;
  void Reset();

 private:
  std::unique_ptr<std::array<std::uint32_t, kBins + 1>> bins_;
  std::uint64_t count_ = 0;
  std::chrono::nanoseconds max_{0};
};

/// A summary in microseconds, for logs, the exported JSON and docs/controller.md.
struct TimingSummary {
  std::uint64_t samples = 0;
  double p50_us = 0.0;
  double p99_us = 0.0;
  double p999_us = 0.0;
  double max_us = 0.0;
};
TimingSummary Summarise(const DurationHistogram& histogram);

/// The three series of one cyclic thread, plus overruns (ticks that ended after the next deadline).
struct TickStatistics {
  DurationHistogram compute;
  DurationHistogram wakeup_latency;
  DurationHistogram period_jitter;
  std::uint64_t overruns = 0;
  /// JSON object {"compute_us": {...}, "wakeup_latency_us": {...}, "period_jitter_us": {...},
  /// "overruns": N, "period_us": P} with p50/p99/p99_9/max/samples per series (allocates).
  std::string ToJson(std::chrono::microseconds period) const;
  /// One line for the log (allocates).
  std::string ToText() const;
};

}  // namespace ioct::firmware
