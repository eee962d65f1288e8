// SPDX-License-Identifier: MIT
// plan: the library side of `kiloservo plan POINTS.csv` — via points from a CSV file to a
// sampled trajectory (and optionally a plot).
//
// The CSV has the columns t,position[,velocity[,acceleration]] (by name; an empty cell leaves
// that derivative free). run_plan() validates everything first — the file, every cell, every
// via point, the sample times — reporting every violation one line each, then builds the
// trajectory (`single`: the one polynomial; `segments`: two-point cubics; `quintic`: piecewise
// quintics with continuous acceleration) and returns the CSV text
// t,position,velocity,acceleration,jerk at the requested times. A plot, if asked for, is written
// atomically and only after everything else succeeded; a single polynomial that swings far
// between its points gets a warning (kSwingRatio). Set-up code: it allocates.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/io/csv.hpp"
#include "kiloservo/traj/via_point.hpp"

namespace kiloservo::traj {

enum class PlanMethod { kSingle, kSegments, kQuintic };

struct PlanOptions {
  std::string points_path;
  PlanMethod method = PlanMethod::kSingle;
  std::optional<double> rate_hz;  // samples per second over the span
  std::vector<double> at_s;       // explicit sample times (instead of a rate)
  std::string plot_path;          // empty: no plot
};

// Without --rate or --at: this rate, but at most kDefaultMaxSamples samples over the span.
inline constexpr double kDefaultRateHz = 1000.0;
inline constexpr std::size_t kDefaultMaxSamples = 10001;
inline constexpr std::size_t kMaxSamples = 10'000'000;

Expected<PlanMethod> parse_plan_method(std::string_view name);

struct CsvViaPoints {
  std::vector<ViaPoint> points;
  std::vector<std::size_t> lines;  // the input line of each point
};
// Via points from a parsed table; `source` names it in messages.
Expected<CsvViaPoints> via_points_from_csv(const io::CsvTable& table, std::string_view source);

struct PlanResult {
  std::string csv;                    // t,position,velocity,acceleration,jerk
  std::vector<std::string> warnings;  // one line each, for the terminal
};

// The single polynomial through many points, or unevenly spaced ones, may meet every point and
// swing far between them (Runge's phenomenon: the conditions are met, the path is not one a
// stage can follow). Its peak speed over the span is compared with the fastest chord between
// consecutive points and the fastest velocity given; beyond kSwingRatio times that, a warning.
// (A rest-to-rest quintic peaks at 1.875 times its chord.)
inline constexpr double kSwingRatio = 3.0;

// The whole command over an already-read CSV text (testable without files, except the plot).
Expected<PlanResult> run_plan(std::string_view csv_text, const PlanOptions& options);
// Reads options.points_path, then as above.
Expected<PlanResult> run_plan(const PlanOptions& options);

}  // namespace kiloservo::traj
