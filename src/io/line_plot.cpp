// SPDX-License-Identifier: MIT
#include "kiloservo/io/line_plot.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>

#include <plplot/plplot.h>

#include "kiloservo/io/atomic_file.hpp"

namespace kiloservo::io {

namespace {

// Palette (cmap0 indices 1..): blue, red, green, orange, purple, brown, grey, cyan.
constexpr std::array<std::array<int, 3>, 8> kPalette = {{{31, 119, 180},
                                                         {214, 39, 40},
                                                         {44, 160, 44},
                                                         {255, 127, 14},
                                                         {148, 103, 189},
                                                         {140, 86, 75},
                                                         {127, 127, 127},
                                                         {23, 190, 207}}};
constexpr int kBlack = 15;

Error check(const LinePlot& plot, const std::string& path) {
  Error errors;
  if (plot.panels.empty()) errors.add(path + ": a plot needs at least one panel");
  if (plot.width_px < 100 || plot.width_px > 10000 || plot.panel_height_px < 50 ||
      plot.panel_height_px > 5000) {
    errors.add(path + ": plot size " + std::to_string(plot.width_px) + " x " +
               std::to_string(plot.panel_height_px) +
               " px per panel is outside [100, 10000] x [50, 5000]");
  }
  for (std::size_t p = 0; p < plot.panels.size(); ++p) {
    for (std::size_t s = 0; s < plot.panels[p].series.size(); ++s) {
      const auto& series = plot.panels[p].series[s];
      const std::string name = path + ": panel " + std::to_string(p) + ", series " +
                               std::to_string(s) + " (" + series.label + ")";
      if (series.x.size() != series.y.size()) {
        errors.add(name + ": " + std::to_string(series.x.size()) + " x values but " +
                   std::to_string(series.y.size()) + " y values");
      }
      const auto finite = [](double v) { return std::isfinite(v); };
      if (!std::all_of(series.x.begin(), series.x.end(), finite) ||
          !std::all_of(series.y.begin(), series.y.end(), finite)) {
        errors.add(name + ": a value is not finite");
      }
    }
  }
  return errors;
}

// A range with a margin; a flat or empty one gets a unit width.
std::pair<double, double> padded(double lo, double hi, double margin) {
  if (!(lo <= hi)) return {0.0, 1.0};
  if (hi - lo <= 1e-12 * std::max(1.0, std::abs(hi))) {
    const double w = std::max(1.0, std::abs(hi)) * 0.05;
    return {lo - w, hi + w};
  }
  const double m = (hi - lo) * margin;
  return {lo - m, hi + m};
}

int plplot_exit_handler(PLCHAR_VECTOR message) {
  std::fprintf(stderr, "plplot: %s\n", message);
  return 1;
}

// The page's margins in pixels, whatever the number of panels (as fractions of the page, a
// single panel's x label fell off its foot): the title above, the tick labels and the x label
// below, and between panels the tick labels' room.
constexpr int kTopPx = 50, kBottomPx = 40, kGapPx = 46, kPanelTopPx = 10;

int page_height_px(const LinePlot& plot) {
  return plot.panel_height_px * static_cast<int>(plot.panels.size()) + 60;
}

void render(const LinePlot& plot) {
  double x_lo = INFINITY, x_hi = -INFINITY;
  for (const auto& panel : plot.panels) {
    for (const auto& series : panel.series) {
      for (double x : series.x) {
        x_lo = std::min(x_lo, x);
        x_hi = std::max(x_hi, x);
      }
    }
  }
  const auto [x_min, x_max] = padded(x_lo, x_hi, 0.01);
  const auto n_panels = static_cast<double>(plot.panels.size());
  const double page = page_height_px(plot);
  const double top = 1.0 - kTopPx / page, bottom = kBottomPx / page;
  const double height = (top - bottom) / n_panels;
  for (std::size_t p = 0; p < plot.panels.size(); ++p) {
    const auto& panel = plot.panels[p];
    double y_lo = INFINITY, y_hi = -INFINITY;
    for (const auto& series : panel.series) {
      for (double y : series.y) {
        y_lo = std::min(y_lo, y);
        y_hi = std::max(y_hi, y);
      }
    }
    const auto [y_min, y_max] = padded(y_lo, y_hi, 0.06);
    const double vp_top = top - height * static_cast<double>(p);
    plvpor(0.135, 0.97, vp_top - height + kGapPx / page,
           vp_top - kPanelTopPx / page);  // room for 5-digit ticks
    plwind(x_min, x_max, y_min, y_max);
    plsyax(5, 0);  // up to 5 digits before a "(x10^n)" scale, which can collide with the label
    plcol0(kBlack);
    pllsty(1);
    plwidth(1.0);
    const bool last = p + 1 == plot.panels.size();
    plbox(last ? "bcnstg" : "bcstg", 0.0, 0, "bcnstvg", 0.0, 0);
    plmtex("l", 6.4, 0.5, 0.5, panel.y_label.c_str());
    if (last) plmtex("b", 2.8, 0.5, 0.5, plot.x_label.c_str());
    if (p == 0) plmtex("t", 1.2, 0.5, 0.5, plot.title.c_str());

    std::vector<PLINT> opt, line_colors, line_styles, symbol_colors, symbol_numbers, text_colors;
    std::vector<PLFLT> line_widths, symbol_scales;
    std::vector<const char*> texts, symbols;
    int next_color = 0;
    for (const auto& series : panel.series) {
      const int color =
          1 + (series.color >= 0 ? series.color : next_color++) % static_cast<int>(kPalette.size());
      plcol0(color);
      const auto n = static_cast<PLINT>(series.x.size());
      const bool markers = series.style == PlotSeries::Style::kMarkers;
      const PLINT style = series.style == PlotSeries::Style::kDashed   ? 3
                          : series.style == PlotSeries::Style::kDotted ? 2
                                                                       : 1;
      if (markers) {
        plssym(0.0, 1.3);
        plpoin(n, series.x.data(), series.y.data(), 17);
      } else {
        pllsty(style);
        plwidth(2.0);
        plline(n, series.x.data(), series.y.data());
        pllsty(1);
        plwidth(1.0);
      }
      if (series.label.empty()) continue;
      opt.push_back(markers ? PL_LEGEND_SYMBOL : PL_LEGEND_LINE);
      line_colors.push_back(color);
      line_styles.push_back(style);
      line_widths.push_back(2.0);
      symbol_colors.push_back(color);
      symbol_scales.push_back(1.0);
      symbol_numbers.push_back(markers ? 1 : 0);
      symbols.push_back("#(850)");
      text_colors.push_back(kBlack);
      texts.push_back(series.label.c_str());
    }
    if (!texts.empty()) {
      PLFLT legend_width = 0.0, legend_height = 0.0;
      plscol0a(0, 255, 255, 255, 0.85);
      pllegend(&legend_width, &legend_height, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
               PL_POSITION_TOP | PL_POSITION_RIGHT | PL_POSITION_INSIDE, 0.01, 0.02, 0.06, 0,
               kBlack, 1, 0, 0, static_cast<PLINT>(texts.size()), opt.data(), 0.8, 0.8, 1.5, 0.0,
               text_colors.data(), texts.data(), nullptr, nullptr, nullptr, nullptr,
               line_colors.data(), line_styles.data(), line_widths.data(), symbol_colors.data(),
               symbol_scales.data(), symbol_numbers.data(), symbols.data());
      plscol0a(0, 255, 255, 255, 1.0);
    }
  }
}

}  // namespace

Expected<void> write_line_plot(const std::string& path, const LinePlot& plot) {
  if (Error errors = check(plot, path); !errors.empty()) return errors;
  auto file = AtomicFile::create(path);
  if (!file) return file.error();

  PLINT previous_stream = 0;
  plgstrm(&previous_stream);
  PLINT stream = 0;
  plmkstrm(&stream);
  if (stream < 0) return Error(path + ": cannot open a PLplot stream");
  plsexit(plplot_exit_handler);
  plsdev("pngcairo");
  plsfnam(file->temp_path().c_str());  // PLplot writes the temporary; commit() renames it
  plspage(0.0, 0.0, plot.width_px, page_height_px(plot), 0, 0);
  plscol0(0, 255, 255, 255);  // background
  plscol0(kBlack, 0, 0, 0);
  for (std::size_t i = 0; i < kPalette.size(); ++i) {
    plscol0(static_cast<PLINT>(i + 1), kPalette[i][0], kPalette[i][1], kPalette[i][2]);
  }
  plinit();
  pladv(0);
  plschr(0.0, 0.9);
  render(plot);
  plend1();
  plsstrm(previous_stream);
  return file->commit();
}

}  // namespace kiloservo::io
