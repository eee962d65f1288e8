// SPDX-License-Identifier: MIT
// libFuzzer target: the CSV reader, then the via points it yields through `plan`'s checks and
// the polynomial and segment solves. Nothing may crash, hang or trip a sanitizer; an error is a
// fine answer.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "kiloservo/io/csv.hpp"
#include "kiloservo/traj/plan.hpp"
#include "kiloservo/traj/polynomial_trajectory.hpp"
#include "kiloservo/traj/segment_trajectory.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto table = kiloservo::io::parse_csv(text, "fuzz.csv");
  if (!table) return 0;
  auto points = kiloservo::traj::via_points_from_csv(*table, "fuzz.csv");
  if (!points) return 0;
  auto traj = kiloservo::traj::PolynomialTrajectory::create(points->points);
  if (traj) {
    const double t = 0.5 * (traj->t_begin_s() + traj->t_end_s());
    volatile double sink = traj->at(t).q;
    (void)sink;
  }
  for (const bool cubic : {true, false}) {
    auto segments = cubic ? kiloservo::traj::SegmentTrajectory::cubic(points->points)
                          : kiloservo::traj::SegmentTrajectory::quintic(points->points);
    if (!segments) continue;
    const double t = 0.5 * (segments->t_begin_s() + segments->t_end_s());
    volatile double sink = segments->at(t).j;
    (void)sink;
  }
  return 0;
}
