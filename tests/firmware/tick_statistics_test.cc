#include "ioct/firmware/tick_statistics.h"

#include <doctest/doctest.h>

#include <nlohmann/json.hpp>

using namespace ioct::firmware;
using std::chrono::microseconds;
using std::chrono::nanoseconds;

TEST_CASE("DurationHistogram percentiles match a known distribution at 1 us resolution") {
  DurationHistogram histogram;
  for (int us = 1; us <= 1000; ++us) histogram.Record(microseconds(us) - nanoseconds(500));
  CHECK(histogram.count() == 1000);
  CHECK(histogram.Percentile(0.5) == microseconds(500));
  CHECK(histogram.Percentile(0.99) == microseconds(990));
  CHECK(histogram.Percentile(0.999) == microseconds(999));
  CHECK(histogram.max() == microseconds(1000) - nanoseconds(500));
}

TEST_CASE("DurationHistogram reports the exact maximum for samples beyond its range") {
  DurationHistogram histogram;
  histogram.Record(microseconds(10));
  histogram.Record(std::chrono::milliseconds(250));
  CHECK(histogram.Percentile(1.0) == std::chrono::milliseconds(250));
  CHECK(histogram.Percentile(0.5) == microseconds(11));
  histogram.Reset();
  CHECK(histogram.count() == 0);
  CHECK(histogram.Percentile(0.5) == nanoseconds(0));
}

TEST_CASE("TickStatistics exports every series as JSON") {
  TickStatistics statistics;
  statistics.compute.Record(microseconds(12));
  statistics.overruns = 2;
  const nlohmann::json json = nlohmann::json::parse(statistics.ToJson(microseconds(2000)));
  CHECK(json.at("period_us") == 2000);
  CHECK(json.at("overruns") == 2);
  CHECK(json.at("compute_us").at("p99").get<double>() == doctest::Approx(12.0));
  CHECK(json.at("wakeup_latency_us").at("samples") == 0);
  CHECK(statistics.ToText().find("overruns 2") != std::string::npos);
}
