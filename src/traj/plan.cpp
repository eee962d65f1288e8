// SPDX-License-Identifier: MIT
#include "kiloservo/traj/plan.hpp"

#include <charconv>
#include <cmath>
#include <functional>
#include <optional>
#include <span>
#include <string>

#include "kiloservo/io/config_schema.hpp"
#include "kiloservo/io/image_file.hpp"
#include "kiloservo/io/line_plot.hpp"
#include "kiloservo/traj/polynomial_trajectory.hpp"
#include "kiloservo/traj/segment_trajectory.hpp"

namespace kiloservo::traj {

Expected<PlanMethod> parse_plan_method(std::string_view name) {
  if (name == "single") return PlanMethod::kSingle;
  if (name == "segments") return PlanMethod::kSegments;
  if (name == "quintic") return PlanMethod::kQuintic;
  return Error("--method '" + std::string(name) + "': must be one of single, segments, quintic");
}

Expected<CsvViaPoints> via_points_from_csv(const io::CsvTable& table, std::string_view source) {
  const std::string src(source);
  Error errors;
  static constexpr const char* kKnown[] = {"t", "position", "velocity", "acceleration"};
  for (const auto& name : table.columns) {
    bool known = false;
    for (const char* k : kKnown) known = known || name == k;
    if (!known) {
      errors.add(src + ": header: unknown column '" + name +
                 "' (the columns are t, position and optionally velocity, acceleration)");
    }
  }
  const auto t_col = table.column("t");
  const auto q_col = table.column("position");
  const auto v_col = table.column("velocity");
  const auto a_col = table.column("acceleration");
  if (!t_col) errors.add(src + ": header: no column 't' (the via point times, s)");
  if (!q_col) errors.add(src + ": header: no column 'position' (the via point positions, µm)");
  if (table.rows.empty()) errors.add(src + ": no via points (no rows after the header)");
  if (!errors.empty()) return errors;
  CsvViaPoints out;
  for (const auto& row : table.rows) {
    const std::string where = src + ":" + std::to_string(row.line) + ": ";
    const auto& t = row.cells[*t_col];
    const auto& q = row.cells[*q_col];
    if (!t)
      errors.add(where + "column " + std::to_string(*t_col + 1) +
                 " (t) is empty: every via point needs a time");
    if (!q) {
      errors.add(where + "column " + std::to_string(*q_col + 1) +
                 " (position) is empty: every via point needs a position");
    }
    ViaPoint p{t.value_or(0.0), q.value_or(0.0)};
    if (v_col) p.v = row.cells[*v_col];
    if (a_col) p.a = row.cells[*a_col];
    out.points.push_back(p);
    out.lines.push_back(row.line);
  }
  if (!errors.empty()) return errors;
  return out;
}

namespace {

std::string number(double v) {
  char buffer[64];
  const auto r = std::to_chars(buffer, buffer + sizeof buffer, v);
  return std::string(buffer, r.ptr);
}

Expected<std::vector<double>> sample_times(const PlanOptions& options, double t0, double t1) {
  Error errors;
  std::vector<double> times;
  const double span = t1 - t0;
  if (options.rate_hz && !options.at_s.empty()) {
    errors.add("--rate and --at: give one of them, not both");
  } else if (!options.at_s.empty()) {
    const double slack = 1e-9 * std::max(1.0, std::abs(span));
    for (double t : options.at_s) {
      if (!std::isfinite(t)) {
        errors.add("--at " + io::format_number(t) + ": not a finite time");
      } else if (t < t0 - slack || t > t1 + slack) {
        errors.add("--at " + io::format_number(t) + ": outside the span [" + io::format_number(t0) +
                   ", " + io::format_number(t1) + "] of the via points");
      }
      times.push_back(t);
    }
  } else if (options.rate_hz) {
    const double rate = *options.rate_hz;
    if (!std::isfinite(rate) || !(rate > 0.0)) {
      errors.add("--rate " + io::format_number(rate) + ": must be a finite rate > 0 Hz");
    } else {
      const double n = std::floor(span * rate * (1.0 + 1e-12)) + 1.0;
      if (!(n <= static_cast<double>(kMaxSamples))) {
        errors.add("--rate " + io::format_number(rate) + ": gives " + io::format_number(n) +
                   " samples over the span of " + io::format_number(span) + " s; the maximum is " +
                   std::to_string(kMaxSamples));
      } else {
        const auto count = static_cast<std::size_t>(n);
        for (std::size_t i = 0; i < count; ++i) times.push_back(t0 + static_cast<double>(i) / rate);
      }
    }
  } else {
    std::size_t count =
        static_cast<std::size_t>(std::floor(span * kDefaultRateHz * (1.0 + 1e-12))) + 1;
    if (count > kDefaultMaxSamples || !(span * kDefaultRateHz < 1e18)) {
      count = kDefaultMaxSamples;
      for (std::size_t i = 0; i < count; ++i) {
        times.push_back(t0 + span * static_cast<double>(i) / static_cast<double>(count - 1));
      }
    } else {
      for (std::size_t i = 0; i < count; ++i) {
        times.push_back(t0 + static_cast<double>(i) / kDefaultRateHz);
      }
    }
  }
  if (!errors.empty()) return errors;
  return times;
}

Expected<void> plot_trajectory(const std::string& path, const std::function<State(double)>& at,
                               const std::vector<ViaPoint>& points, std::string_view method) {
  io::LinePlot plot;
  plot.title = "kiloservo plan: " + std::string(method) + ", " + std::to_string(points.size()) +
               " via points";
  plot.x_label = "t [s]";
  io::PlotSeries q, v, a;
  for (auto* s : {&q, &v, &a}) s->label = "trajectory";
  const double t0 = points.front().t_s;
  const double t1 = points.back().t_s;
  constexpr int kSamples = 2000;
  for (int i = 0; i <= kSamples; ++i) {
    const double t = points.size() == 1 ? t0 : t0 + (t1 - t0) * i / kSamples;
    const State s = at(t);
    q.x.push_back(t);
    q.y.push_back(s.q);
    v.x.push_back(t);
    v.y.push_back(s.v);
    a.x.push_back(t);
    a.y.push_back(s.a);
  }
  io::PlotSeries qp, vp, ap;
  qp.label = "via points";
  vp.label = "given velocity";
  ap.label = "given acceleration";
  for (auto* s : {&qp, &vp, &ap}) s->style = io::PlotSeries::Style::kMarkers;
  for (const auto& p : points) {
    qp.x.push_back(p.t_s);
    qp.y.push_back(p.q);
    if (p.v) {
      vp.x.push_back(p.t_s);
      vp.y.push_back(*p.v);
    }
    if (p.a) {
      ap.x.push_back(p.t_s);
      ap.y.push_back(*p.a);
    }
  }
  plot.panels.push_back({"position [um]", {q, qp}});
  plot.panels.push_back({"velocity [um/s]", {v, vp}});
  plot.panels.push_back({"acceleration [um/s^2]", {a, ap}});
  for (auto& panel : plot.panels) {
    if (panel.series[1].x.empty()) panel.series.pop_back();
  }
  return io::write_line_plot(path, plot);
}

// The single polynomial's swing (see kSwingRatio): its peak speed, 32 samples an interval, against
// the fastest chord and given velocity; empty when within the ratio.
std::optional<std::string> swing_warning(const PolynomialTrajectory& traj,
                                         std::span<const ViaPoint> points) {
  double reference = 0.0;
  for (std::size_t k = 0; k < points.size(); ++k) {
    if (points[k].v) reference = std::max(reference, std::abs(*points[k].v));
    if (k > 0) {
      reference = std::max(reference, std::abs((points[k].q - points[k - 1].q) /
                                               (points[k].t_s - points[k - 1].t_s)));
    }
  }
  double peak = 0.0, peak_t = points.front().t_s;
  constexpr int kPerInterval = 32;
  for (std::size_t k = 0; k + 1 < points.size(); ++k) {
    for (int i = 0; i < kPerInterval; ++i) {
      const double t = points[k].t_s + (points[k + 1].t_s - points[k].t_s) * i / kPerInterval;
      if (const double v = std::abs(traj.at(t).v); v > peak) {
        peak = v;
        peak_t = t;
      }
    }
  }
  if (!(peak > kSwingRatio * reference) || reference == 0.0) return std::nullopt;
  return "warning: the single polynomial (degree " + std::to_string(traj.degree()) +
         ") swings between the via points: its speed reaches " + number(peak) +
         " um/s at t = " + number(peak_t) + " s, " + number(std::round(peak / reference)) +
         " times the fastest chord or given velocity (" + number(reference) +
         " um/s); --method quintic stays with the points";
}

}  // namespace

Expected<PlanResult> run_plan(std::string_view csv_text, const PlanOptions& options) {
  const std::string source = options.points_path.empty() ? "<input>" : options.points_path;
  auto table = io::parse_csv(csv_text, source);
  if (!table) return table.error();
  auto csv_points = via_points_from_csv(*table, source);
  if (!csv_points) return csv_points.error();
  const auto& points = csv_points->points;
  const ViaPointSource from{source, csv_points->lines};

  std::function<State(double)> at;
  const char* method_name = "single polynomial";
  Error errors;
  PlanResult result;
  if (options.method == PlanMethod::kSingle) {
    auto traj = PolynomialTrajectory::create(points, from);
    if (traj) {
      at = [t = *traj](double time) { return t.at(time); };
      method_name = "single polynomial";
      if (auto warning = swing_warning(*traj, points)) result.warnings.push_back(*warning);
    } else {
      errors.merge(traj.error());
    }
  } else {
    const bool cubic = options.method == PlanMethod::kSegments;
    auto traj =
        cubic ? SegmentTrajectory::cubic(points, from) : SegmentTrajectory::quintic(points, from);
    if (traj) {
      at = [t = *traj](double time) { return t.at(time); };
      method_name = cubic ? "two-point cubic segments" : "quintic segments";
    } else {
      errors.merge(traj.error());
    }
  }
  const double t0 = points.front().t_s, t1 = points.back().t_s;
  auto times = std::isfinite(t0) && std::isfinite(t1) && t1 >= t0
                   ? sample_times(options, t0, t1)
                   : Expected<std::vector<double>>(std::vector<double>{});
  if (!times) errors.merge(times.error());
  if (!errors.empty()) return errors;

  std::string& out = result.csv;
  out = "t,position,velocity,acceleration,jerk\n";
  out.reserve(out.size() + times->size() * 96);
  for (double t : *times) {
    const State s = at(t);
    out += number(t) + ',' + number(s.q) + ',' + number(s.v) + ',' + number(s.a) + ',' +
           number(s.j) + '\n';
  }
  if (!options.plot_path.empty()) {
    if (auto plotted = plot_trajectory(options.plot_path, at, points, method_name); !plotted) {
      return plotted.error();
    }
  }
  return result;
}

Expected<PlanResult> run_plan(const PlanOptions& options) {
  auto bytes = io::read_file_bytes(options.points_path);
  if (!bytes) return bytes.error();
  return run_plan(std::string_view(reinterpret_cast<const char*>(bytes->data()), bytes->size()),
                  options);
}

}  // namespace kiloservo::traj
