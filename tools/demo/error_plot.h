#pragma once
/// @file PNG plot of tip-to-target error distributions (one column of points with mean +- std per
/// group), like the paper's error figure.

#include <string>
#include <vector>

namespace ioct::demo {

/// One group of errors, um.
struct ErrorGroup {
  std::string label;
  std::vector<double> errors_um;
  double paper_mean_um = -1.0;  ///< the paper's mean for comparison; < 0: none
};

/// Draws the groups and writes `path` (PNG). Returns false when OpenCV could not write the file.
[[nodiscard]] bool WriteErrorPlot(const std::vector<ErrorGroup>& groups, const std::string& title,
                                  const std::string& path);

}  // namespace ioct::demo
