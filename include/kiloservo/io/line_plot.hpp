// SPDX-License-Identifier: MIT
// LinePlot: a PNG figure of stacked panels sharing one x axis, several series per panel.
//
// Describe the figure as data (title, x label, panels with a y label and named series, each a
// line, a dashed line or markers), then write_line_plot() renders it with PLplot's pngcairo
// device into a temporary file beside the target and renames it over the target (AtomicFile):
// the PNG appears whole or not at all. A legend is drawn in every panel that has named series.
// Set-up / reporting only: it allocates, and PLplot's global state makes it single-threaded.
#pragma once

#include <string>
#include <vector>

#include "kiloservo/core/expected.hpp"

namespace kiloservo::io {

struct PlotSeries {
  enum class Style { kLine, kDashed, kDotted, kMarkers };
  std::string label;  // empty: not in the legend
  std::vector<double> x;
  std::vector<double> y;
  Style style = Style::kLine;
  int color = -1;  // index into the palette; -1: the next one in the panel
};

struct PlotPanel {
  std::string y_label;
  std::vector<PlotSeries> series;
};

struct LinePlot {
  std::string title;
  std::string x_label;
  std::vector<PlotPanel> panels;
  int width_px = 1200;
  int panel_height_px = 320;
};

// Checks the figure (at least one panel, x and y of equal length, finite values) and writes it.
Expected<void> write_line_plot(const std::string& path, const LinePlot& plot);

}  // namespace kiloservo::io
