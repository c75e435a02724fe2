#include "tip_error_breakdown.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <numeric>

namespace ioct::eval {
namespace {

nlohmann::json ComponentStats(const std::vector<TipErrorRecord>& records,
                              const std::function<double(const TipErrorRecord&)>& value) {
  std::vector<double> magnitudes;
  double sum = 0.0;
  for (const TipErrorRecord& r : records) {
    magnitudes.push_back(std::abs(value(r)));
    sum += value(r);
  }
  return {{"median_abs", Quantile(magnitudes, 0.5)},
          {"p95_abs", Quantile(magnitudes, 0.95)},
          {"mean", records.empty() ? std::nan("") : sum / static_cast<double>(records.size())}};
}

nlohmann::json GroupStats(const std::vector<TipErrorRecord>& records) {
  return {
      {"count", records.size()},
      {"tip_um", ComponentStats(records, [](const TipErrorRecord& r) { return r.error.norm_um; })},
      {"along_um", ComponentStats(records, [](const TipErrorRecord& r) { return r.error.along_um; })},
      {"lateral_um", ComponentStats(records, [](const TipErrorRecord& r) { return r.error.lateral_um; })},
      {"normal_um", ComponentStats(records, [](const TipErrorRecord& r) { return r.error.normal_um; })},
      {"theta_z_deg", ComponentStats(records, [](const TipErrorRecord& r) { return r.theta_z_error_deg; })},
      {"theta_y_deg", ComponentStats(records, [](const TipErrorRecord& r) { return r.theta_y_error_deg; })}};
}

}  // namespace

double Quantile(std::vector<double> values, double q) {
  if (values.empty()) return std::nan("");
  std::sort(values.begin(), values.end());
  const double position = q * static_cast<double>(values.size() - 1);
  const std::size_t low = static_cast<std::size_t>(std::floor(position));
  const std::size_t high = std::min(low + 1, values.size() - 1);
  return values[low] + (position - static_cast<double>(low)) * (values[high] - values[low]);
}

TipErrorComponents DecomposeTipError(const Eigen::Vector3d& error_V_um, double theta_z_rad,
                                     double theta_y_rad) {
  const Eigen::Vector3d x_N(std::cos(theta_y_rad) * std::sin(theta_z_rad),
                            std::cos(theta_y_rad) * std::cos(theta_z_rad), std::sin(theta_y_rad));
  const Eigen::Vector3d y_N(-std::cos(theta_z_rad), std::sin(theta_z_rad), 0.0);
  const Eigen::Vector3d z_N = x_N.cross(y_N);
  return {.along_um = error_V_um.dot(x_N),
          .lateral_um = error_V_um.dot(y_N),
          .normal_um = error_V_um.dot(z_N),
          .norm_um = error_V_um.norm()};
}

nlohmann::json TipErrorBreakdown(const std::vector<TipErrorRecord>& records) {
  std::map<std::string, std::vector<TipErrorRecord>> groups;
  for (const TipErrorRecord& r : records) {
    groups["all"].push_back(r);
    groups["scene=" + r.scene].push_back(r);
    groups["contact=" + r.contact_state].push_back(r);
    groups["needle=" + r.needle_kind].push_back(r);
  }
  nlohmann::json out = nlohmann::json::object();
  for (const auto& [name, members] : groups) out[name] = GroupStats(members);
  return out;
}

std::string TipErrorBreakdownTable(const nlohmann::json& breakdown) {
  std::string text =
      "group               n | tip med/p95 um | along med/p95/mean | lateral med/p95/mean | normal "
      "med/p95/mean"
      " | theta_z med deg | theta_y med/mean deg\n";
  auto number = [](const nlohmann::json& v) { return v.is_number() ? v.get<double>() : std::nan(""); };
  for (const auto& [name, g] : breakdown.items()) {
    char line[320];
    std::snprintf(
        line, sizeof line,
        "%-18s %3d | %6.1f %7.1f | %5.1f %6.1f %6.1f | %5.1f %6.1f %6.1f | %5.1f %6.1f %6.1f | %6.2f | "
        "%5.2f %6.2f\n",
        name.c_str(), g["count"].get<int>(), number(g["tip_um"]["median_abs"]),
        number(g["tip_um"]["p95_abs"]), number(g["along_um"]["median_abs"]), number(g["along_um"]["p95_abs"]),
        number(g["along_um"]["mean"]), number(g["lateral_um"]["median_abs"]),
        number(g["lateral_um"]["p95_abs"]), number(g["lateral_um"]["mean"]),
        number(g["normal_um"]["median_abs"]), number(g["normal_um"]["p95_abs"]),
        number(g["normal_um"]["mean"]), number(g["theta_z_deg"]["median_abs"]),
        number(g["theta_y_deg"]["median_abs"]), number(g["theta_y_deg"]["mean"]));
    text += line;
  }
  return text;
}

}  // namespace ioct::eval
