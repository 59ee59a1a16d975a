// Minimal line plots written as PNG (for benchmark studies), drawn with OpenCV.
#pragma once

#include <string>
#include <vector>

namespace reflpose {

struct PlotSeries {
  std::string name;        // legend entry
  std::vector<double> x;   // abscissae
  std::vector<double> y;   // ordinates (same length)
};

struct PlotPanel {
  std::string title;
  std::string xlabel;
  std::string ylabel;
  std::vector<PlotSeries> series;
};

// Writes panels side by side into one PNG. Throws std::runtime_error on write failure.
void WritePlotPng(const std::vector<PlotPanel>& panels, const std::string& path);

}  // namespace reflpose
