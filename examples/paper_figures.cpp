// SPDX-License-Identifier: MIT
// Reproduces the paper's Figures 4 and 5 (section 5.3) and its 15th-degree 8-point case, with
// PNG plots and a table of smoothness metrics, then measures how noise in the feature spacing
// is amplified as the number of points (the degree) grows.
//
//   paper_figures [OUT_DIR] [SEED]      (defaults: paper_figures, 2010)
//
// Set-up as in the paper: feature points at t = 0, 1, 2, ... s, spacing 240 µm with ~11 %
// relative standard deviation, the same fixed velocity (240 µm/s) at every point. A feature is
// 220 µm wide, so the camera is over it for ±110 µm / 240 µm/s ≈ ±0.46 s around its crossing.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "kiloservo/core/random.hpp"
#include "kiloservo/io/atomic_file.hpp"
#include "kiloservo/io/line_plot.hpp"
#include "kiloservo/traj/polynomial_trajectory.hpp"
#include "kiloservo/traj/replanner.hpp"
#include "kiloservo/traj/segment_trajectory.hpp"
#include "kiloservo/traj/smoothness.hpp"

namespace {

using namespace kiloservo;
using namespace kiloservo::traj;

constexpr double kPitchUm = 240.0;
constexpr double kVelocity = 240.0;  // µm/s: one pitch per second
constexpr double kRelStd = 0.11;
constexpr double kHalfWindowS = 110.0 / kVelocity;

std::vector<ViaPoint> feature_points(std::size_t n, std::uint64_t seed, bool acceleration) {
  Xoshiro256pp rng(seed);
  NormalSampler normal;
  std::vector<ViaPoint> points;
  double q = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    ViaPoint p{static_cast<double>(k), q, kVelocity};
    if (acceleration) p.a = 0.0;
    points.push_back(p);
    q += kPitchUm * (1.0 + kRelStd * normal(rng));
  }
  return points;
}

struct Candidate {
  std::string name;
  std::function<State(double)> at;
  double acceleration_step = 0.0;
};

SmoothnessMetrics metrics(const Candidate& c, const std::vector<ViaPoint>& points) {
  std::vector<double> crossings;
  for (const auto& p : points) crossings.push_back(p.t_s);
  auto windows = feature_windows(crossings, kHalfWindowS);
  // Keep the windows inside the span (the end features are only half covered).
  windows.front().t_begin_s = points.front().t_s;
  windows.back().t_end_s = points.back().t_s;
  struct Adapter {
    const Candidate* c;
    State at(double t) const { return c->at(t); }
  };
  return measure_smoothness(Adapter{&c}, points.front().t_s, points.back().t_s, kVelocity, windows);
}

std::string row(const Candidate& c, const SmoothnessMetrics& m) {
  char buffer[512];
  std::snprintf(
      buffer, sizeof buffer, "| %-40s | %8.1f | %8.1f | %9.1f | %11.4g | %9.1f | %7.2f | %8.1f |\n",
      c.name.c_str(), m.peak_acceleration, m.rms_acceleration, m.peak_jerk,
      m.integrated_squared_jerk, c.acceleration_step, 100.0 * m.peak_ripple, m.peak_velocity_error);
  return buffer;
}

constexpr const char* kHeader =
    "| trajectory                               | peak |a| | rms a    | peak |j|  | ∫j² dt      | "
    "a step    | ripple% | max|v-vd| |\n"
    "|------------------------------------------|----------|----------|-----------|-------------|--"
    "---------|---------|----------|\n";

bool plot(const std::string& path, const std::string& title, const std::vector<Candidate>& cands,
          const std::vector<ViaPoint>& points) {
  io::LinePlot fig;
  fig.title = title;
  fig.x_label = "t [s]";
  io::PlotPanel pos{"position - v*t [um]", {}}, vel{"velocity [um/s]", {}},
      acc{"acceleration [um/s^2]", {}};
  const io::PlotSeries::Style styles[] = {
      io::PlotSeries::Style::kLine, io::PlotSeries::Style::kDashed, io::PlotSeries::Style::kDotted,
      io::PlotSeries::Style::kLine};
  for (std::size_t i = 0; i < cands.size(); ++i) {
    io::PlotSeries q, v, a;
    q.label = v.label = a.label = cands[i].name;
    q.style = v.style = a.style = styles[i % 4];
    const double t0 = points.front().t_s, t1 = points.back().t_s;
    for (int s = 0; s <= 3000; ++s) {
      const double t = t0 + (t1 - t0) * s / 3000.0;
      const State st = cands[i].at(t);
      q.x.push_back(t);
      q.y.push_back(st.q - kVelocity * t);
      v.x.push_back(t);
      v.y.push_back(st.v);
      a.x.push_back(t);
      a.y.push_back(st.a);
    }
    pos.series.push_back(q);
    vel.series.push_back(v);
    acc.series.push_back(a);
  }
  io::PlotSeries marks;
  marks.label = "feature points";
  marks.style = io::PlotSeries::Style::kMarkers;
  marks.color = 7;
  io::PlotSeries vmarks = marks;
  for (const auto& p : points) {
    marks.x.push_back(p.t_s);
    marks.y.push_back(p.q - kVelocity * p.t_s);
    vmarks.x.push_back(p.t_s);
    vmarks.y.push_back(kVelocity);
  }
  pos.series.push_back(marks);
  vel.series.push_back(vmarks);
  fig.panels = {pos, vel, acc};
  auto written = io::write_line_plot(path, fig);
  if (!written) std::fprintf(stderr, "%s\n", written.error().what().c_str());
  return static_cast<bool>(written);
}

Candidate single(const std::string& name, const std::vector<ViaPoint>& points) {
  auto t = PolynomialTrajectory::create(points).value();
  return {name + " (degree " + std::to_string(t.degree()) + ")", [t](double s) { return t.at(s); },
          0.0};
}
Candidate cubics(const std::vector<ViaPoint>& points) {
  auto t = SegmentTrajectory::cubic(points).value();
  return {std::to_string(t.segments()) + " two-point cubics (degree 3)",
          [t](double s) { return t.at(s); }, t.max_acceleration_step()};
}
Candidate quintics(const std::vector<ViaPoint>& points) {
  auto t = SegmentTrajectory::quintic(points).value();
  return {std::to_string(t.segments()) + " quintics, continuous a (degree 5)",
          [t](double s) { return t.at(s); }, t.max_acceleration_step()};
}

// The loop's use: re-plan at every feature crossing through the next `horizon` features, and
// follow each plan only until the next crossing. The stitched reference, over `n` features.
struct Stitched {
  std::vector<double> start;
  std::vector<PolynomialTrajectory> plans;
  State at(double t) const {
    std::size_t k = 0;
    while (k + 1 < start.size() && start[k + 1] <= t) ++k;
    return plans[k].at(t);
  }
};

// Fixed schedule (the paper's): feature k is crossed at t = k s.
Stitched receding(const std::vector<double>& x, std::size_t horizon, bool zero_a) {
  auto planner = Replanner::create({horizon, kVelocity, zero_a, 1e-6}).value();
  Stitched out;
  double t = 0.0;
  State now{x[0], kVelocity, 0.0};
  std::vector<double> times;
  for (std::size_t k = 0; k < x.size(); ++k) times.push_back(static_cast<double>(k));
  for (std::size_t k = 0; k + horizon < x.size(); ++k) {
    const auto status = planner.replan(t, now, std::span(x).subspan(k + 1, horizon),
                                       std::span(times).subspan(k + 1, horizon));
    if (status != ReplanStatus::kOk) break;
    out.start.push_back(t);
    out.plans.push_back(planner.trajectory());
    t = times[k + 1];  // the plan crosses feature k+1 then
    now = planner.at(t);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string out = argc > 1 ? argv[1] : "paper_figures";
  const std::uint64_t seed = argc > 2 ? std::stoull(argv[2]) : 2010;
  std::filesystem::create_directories(out);
  std::string report = "# Paper figures (seed " + std::to_string(seed) + ")\n\n";
  report +=
      "Units: um, s. Ripple: max |v - v_des| / v_des while over a feature (+-0.46 s).\n"
      "'a step': largest jump of acceleration at a point (two-point cubics only).\n";
  bool ok = true;

  struct Case {
    std::string title, file;
    std::size_t n;
    bool fig5;
  };
  const Case cases[] = {
      {"Figure 4: one 4-point polynomial vs three 2-point cubics", "figure4.png", 4, false},
      {"Figure 5: velocity-only vs velocity-and-acceleration constraints", "figure5.png", 4, true},
      {"8 points: the paper's 15th-degree case", "eight_points.png", 8, false},
      {"8 points: velocity-only vs velocity-and-acceleration", "eight_points_acc.png", 8, true},
  };
  for (const auto& c : cases) {
    const auto pv = feature_points(c.n, seed, false);
    const auto pva = feature_points(c.n, seed, true);
    std::vector<Candidate> cands;
    if (c.fig5) {
      cands = {single("velocity only", pv), single("velocity and acceleration", pva)};
    } else {
      cands = {single(std::to_string(c.n) + "-point polynomial", pv), cubics(pv), quintics(pv)};
    }
    report += "\n## " + c.title + " (" + c.file + ")\n\n" + kHeader;
    for (const auto& cand : cands) report += row(cand, metrics(cand, pv));
    ok = plot(out + "/" + c.file, c.title, cands, pv) && ok;
  }

  // Noise amplification: mean and worst over many spacing draws, against the number of points.
  report +=
      "\n## Noise amplification with degree (200 spacing draws each)\n\n"
      "| points | method                    | degree | mean peak ripple% | worst ripple% | mean "
      "peak |a| | worst peak |a| |\n"
      "|--------|---------------------------|--------|-------------------|---------------|---------"
      "------|----------------|\n";
  for (const std::size_t n : {2UL, 3UL, 4UL, 6UL, 8UL, 10UL, 12UL, 16UL}) {
    for (int method = 0; method < 4; ++method) {
      double sum_r = 0, max_r = 0, sum_a = 0, max_a = 0;
      std::size_t degree = 0;
      constexpr int kDraws = 200;
      for (int d = 0; d < kDraws; ++d) {
        const auto pts =
            feature_points(n, seed + 1000 + static_cast<std::uint64_t>(d), method == 1);
        Candidate cand = method <= 1 ? single("", pts) : method == 2 ? cubics(pts) : quintics(pts);
        degree = method == 0 ? 2 * n - 1 : method == 1 ? 3 * n - 1 : method == 2 ? 3 : 5;
        const auto m =
            metrics(cand, feature_points(n, seed + 1000 + static_cast<std::uint64_t>(d), false));
        sum_r += m.peak_ripple;
        max_r = std::max(max_r, m.peak_ripple);
        sum_a += m.peak_acceleration;
        max_a = std::max(max_a, m.peak_acceleration);
      }
      const char* names[] = {"polynomial, v", "polynomial, v and a=0", "two-point cubics",
                             "quintics, continuous a"};
      char line[256];
      std::snprintf(
          line, sizeof line, "| %6zu | %-25s | %6zu | %17.2f | %13.2f | %13.1f | %14.1f |\n", n,
          names[method], degree, 100.0 * sum_r / kDraws, 100.0 * max_r, sum_a / kDraws, max_a);
      report += line;
    }
  }
  // Receding horizon, as the 1 kHz loop uses it: only the first stretch of each plan is flown.
  report +=
      "\n## Receding horizon on the paper's fixed schedule (crossing k at t = k s): re-plan at "
      "each crossing, follow to the next (40 features, 100 draws)\n\n"
      "| horizon | constraints       | degree | mean peak ripple% | worst ripple% | mean peak |a| "
      "| worst peak |a| |\n"
      "|---------|-------------------|--------|-------------------|---------------|---------------|"
      "----------------|\n";
  for (const std::size_t horizon : {1UL, 2UL, 3UL, 4UL, 7UL}) {
    for (const bool zero_a : {false, true}) {
      double sum_r = 0, max_r = 0, sum_a = 0, max_a = 0;
      constexpr int kDraws = 100;
      for (int d = 0; d < kDraws; ++d) {
        const auto pts = feature_points(40, seed + 5000 + static_cast<std::uint64_t>(d), false);
        std::vector<double> x;
        for (const auto& p : pts) x.push_back(p.q);
        const Stitched ref = receding(x, horizon, zero_a);
        // Crossing times of the flown reference; windows of features 2 .. 30.
        std::vector<double> crossings;
        double t = 0.0;
        for (std::size_t k = 1; k < ref.start.size(); ++k) crossings.push_back(t = ref.start[k]);
        const std::vector<double> inner(crossings.begin() + 1, crossings.begin() + 30);
        const auto windows = feature_windows(inner, kHalfWindowS);
        const auto m = measure_smoothness(ref, inner.front(), inner.back(), kVelocity, windows);
        sum_r += m.peak_ripple;
        max_r = std::max(max_r, m.peak_ripple);
        sum_a += m.peak_acceleration;
        max_a = std::max(max_a, m.peak_acceleration);
      }
      char line[256];
      std::snprintf(line, sizeof line,
                    "| %7zu | %-17s | %6zu | %17.2f | %13.2f | %13.1f | %14.1f |\n", horizon,
                    zero_a ? "q, v, a=0 ahead" : "q, v ahead", 3 + horizon * (zero_a ? 3 : 2) - 1,
                    100.0 * sum_r / kDraws, 100.0 * max_r, sum_a / kDraws, max_a);
      report += line;
    }
  }
  std::fputs(report.c_str(), stdout);
  if (auto w = io::write_file_atomically(out + "/metrics.md", report); !w) {
    std::fprintf(stderr, "%s\n", w.error().what().c_str());
    ok = false;
  }
  return ok ? 0 : 1;
}
