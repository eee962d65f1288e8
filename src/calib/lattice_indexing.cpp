// SPDX-License-Identifier: MIT
#include "kiloservo/calib/lattice_indexing.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <deque>
#include <map>
#include <set>
#include <utility>

namespace kiloservo::calib {
namespace {

// The sign-normalised vector: pointing into the half-plane x > 0 (or +y on the y axis).
Vec2 canonical(Vec2 v) noexcept { return (v.x < 0 || (v.x == 0 && v.y < 0)) ? -v : v; }

double distance_up_to_sign(Vec2 a, Vec2 b) noexcept { return std::min(norm(a - b), norm(a + b)); }

struct Candidate {
  Vec2 v;
  int support = 0;
};

// The best-supported short vector among `vectors`, and the mean of its cluster; `excluded`
// removes candidates within 11.5° (sine 0.2) of a direction already chosen (zero: none). Any
// lattice vector not parallel to the first serves, the Gauss reduction finding the basis: on a
// rotated strip of two staggered rows only x - y, 2x - y, ... join them, within 30° of x.
bool vote(const std::vector<Vec2>& vectors, Vec2 excluded, Vec2& out) {
  std::vector<Candidate> candidates;
  candidates.reserve(vectors.size());
  for (const Vec2& v : vectors) {
    if (norm(excluded) > 0) {
      const double sine = std::abs(cross(v, excluded)) / (norm(v) * norm(excluded));
      if (sine < 0.2) continue;
    }
    Candidate c{v, 0};
    for (const Vec2& w : vectors) c.support += distance_up_to_sign(v, w) < 0.1 * norm(v) ? 1 : 0;
    candidates.push_back(c);
  }
  if (candidates.empty()) return false;
  int best = 0;
  for (const auto& c : candidates) best = std::max(best, c.support);
  // Among the well-supported, the shortest: a and 2a are both frequent neighbour vectors.
  const Candidate* chosen = nullptr;
  for (const auto& c : candidates) {
    if (c.support < 0.7 * best || c.support < 2) continue;
    if (chosen == nullptr || norm(c.v) < norm(chosen->v)) chosen = &c;
  }
  if (chosen == nullptr) return false;
  Vec2 sum{};
  int n = 0;
  for (const Vec2& w : vectors) {
    if (norm(chosen->v - w) < 0.1 * norm(chosen->v)) {
      sum += w;
      ++n;
    } else if (norm(chosen->v + w) < 0.1 * norm(chosen->v)) {
      sum -= w;
      ++n;
    }
  }
  out = (1.0 / n) * sum;
  return true;
}

}  // namespace

Expected<LatticeIndexing> index_lattice(std::span<const Vec2> centres, int width_px, int height_px,
                                        const std::string& source,
                                        const LatticeIndexingOptions& options) {
  const auto need = [&](std::size_t found) {
    return Error(source + ": " + std::to_string(found) +
                 " features on the lattice: calibration needs at least " +
                 std::to_string(options.min_points) + ", in a row, a column or a lattice");
  };
  const std::size_t n = centres.size();
  if (n < static_cast<std::size_t>(options.min_points)) return need(n);

  // Vectors to each centre's nearest neighbours.
  const std::size_t k = std::min<std::size_t>(8, n - 1);
  std::vector<Vec2> vectors;
  std::vector<std::pair<double, std::size_t>> near(n);
  for (std::size_t a = 0; a < n; ++a) {
    std::size_t m = 0;
    for (std::size_t b = 0; b < n; ++b) {
      if (b != a) near[m++] = {norm(centres[b] - centres[a]), b};
    }
    std::partial_sort(near.begin(), near.begin() + static_cast<std::ptrdiff_t>(k),
                      near.begin() + static_cast<std::ptrdiff_t>(m));
    for (std::size_t q = 0; q < k; ++q) {
      if (near[q].first > 0) vectors.push_back(canonical(centres[near[q].second] - centres[a]));
    }
  }
  Vec2 b1, b2;
  if (!vote(vectors, {}, b1)) return need(n);
  // A single line of features (a row or a column) has one direction only.
  const bool line = !vote(vectors, b1, b2);
  if (line) b2 = Vec2{-b1.y, b1.x};  // its normal: no step is taken along it
  // Gauss reduction to the shortest basis of the same lattice.
  for (int iteration = 0; iteration < 16 && !line; ++iteration) {
    if (dot(b2, b2) < dot(b1, b1)) std::swap(b1, b2);
    const double mu = std::round(dot(b1, b2) / dot(b1, b1));
    if (mu == 0) break;
    b2 -= mu * b1;
  }
  // The x axis: the one closer to the image's x axis, pointing to +x; y right-handed.
  Vec2 ex = std::abs(b1.x) / norm(b1) >= std::abs(b2.x) / norm(b2) ? b1 : b2;
  Vec2 ey = ex == b1 ? b2 : b1;
  if (ex.x < 0) ex = -ex;
  if (cross(ex, ey) < 0) ey = -ey;
  // Along which axes the lattice is seen (a line: the one it runs along).
  const bool seen_x = !line || ex == b1 || ex == -b1;
  const bool seen_y = !line || !seen_x;

  // Grow the indices from the centre nearest the image centre.
  const Vec2 middle{0.5 * (width_px - 1), 0.5 * (height_px - 1)};
  std::size_t origin = 0;
  for (std::size_t a = 1; a < n; ++a) {
    if (norm(centres[a] - middle) < norm(centres[origin] - middle)) origin = a;
  }
  const double tolerance = options.accept_fraction * std::min(norm(ex), norm(ey));
  std::vector<int> assigned(n, 0);
  std::vector<LatticeIndex2> index(n);
  std::set<std::pair<int, int>> taken;
  std::deque<std::size_t> queue{origin};
  assigned[origin] = 1;
  taken.insert({0, 0});
  // Steps of up to two pitches each way, the shorter first: a missing feature does not cut the
  // lattice, nor do a rotated strip's staggered rows (the next feature along it can be 2x - y
  // away).
  constexpr int kSteps[24][2] = {{1, 0},  {-1, 0},  {0, 1},  {0, -1},  {1, 1},  {1, -1},
                                 {-1, 1}, {-1, -1}, {2, 0},  {-2, 0},  {0, 2},  {0, -2},
                                 {2, 1},  {2, -1},  {-2, 1}, {-2, -1}, {1, 2},  {1, -2},
                                 {-1, 2}, {-1, -2}, {2, 2},  {2, -2},  {-2, 2}, {-2, -2}};
  while (!queue.empty()) {
    const std::size_t a = queue.front();
    queue.pop_front();
    for (const auto& step : kSteps) {
      if ((step[0] != 0 && !seen_x) || (step[1] != 0 && !seen_y)) continue;
      const LatticeIndex2 site{index[a].i + step[0], index[a].j + step[1]};
      if (taken.count({site.i, site.j}) != 0) continue;
      const Vec2 predicted =
          centres[a] + static_cast<double>(step[0]) * ex + static_cast<double>(step[1]) * ey;
      std::size_t best = n;
      double best_distance = tolerance;
      for (std::size_t b = 0; b < n; ++b) {
        const double d = norm(centres[b] - predicted);
        if (assigned[b] == 0 && d < best_distance) {
          best = b;
          best_distance = d;
        }
      }
      if (best == n) continue;
      assigned[best] = 1;
      index[best] = site;
      taken.insert({site.i, site.j});
      queue.push_back(best);
    }
  }

  // A global affine fit rejects what is not on the lattice (a blob that happened to be near a
  // site, a second blob at a site).
  LatticeIndexing result;
  std::vector<std::size_t> members;
  for (std::size_t a = 0; a < n; ++a) {
    if (assigned[a] != 0) members.push_back(a);
  }
  for (int pass = 0; pass < 2 && members.size() >= 3; ++pass) {
    Eigen::MatrixXd design(static_cast<Eigen::Index>(members.size()), 3);
    Eigen::MatrixXd target(static_cast<Eigen::Index>(members.size()), 2);
    for (std::size_t r = 0; r < members.size(); ++r) {
      const auto row = static_cast<Eigen::Index>(r);
      design(row, 0) = index[members[r]].i;
      design(row, 1) = index[members[r]].j;
      design(row, 2) = 1.0;
      target(row, 0) = centres[members[r]].x;
      target(row, 1) = centres[members[r]].y;
    }
    const Eigen::MatrixXd coefficients = design.colPivHouseholderQr().solve(target);
    const Eigen::MatrixXd residual = design * coefficients - target;
    std::vector<std::size_t> kept;
    for (std::size_t r = 0; r < members.size(); ++r) {
      const double d = residual.row(static_cast<Eigen::Index>(r)).norm();
      if (d < tolerance) {
        kept.push_back(members[r]);
      } else {
        assigned[members[r]] = 0;
      }
    }
    members = std::move(kept);
    if (pass == 0) {
      ex = {coefficients(0, 0), coefficients(0, 1)};
      ey = {coefficients(1, 0), coefficients(1, 1)};
    }
  }
  std::set<int> columns, rows;
  for (std::size_t a = 0; a < n; ++a) {
    if (assigned[a] != 0) {
      result.points.push_back({centres[a], index[a]});
      columns.insert(index[a].i);
      rows.insert(index[a].j);
    } else {
      result.rejected_px.push_back(centres[a]);
    }
  }
  result.columns = static_cast<int>(columns.size());
  result.rows = static_cast<int>(rows.size());
  // An axis no two points are apart along is not seen: a single row or column.
  result.axis_x_px = result.columns >= 2 ? ex : Vec2{};
  result.axis_y_px = result.rows >= 2 ? ey : Vec2{};
  if (result.points.size() < static_cast<std::size_t>(options.min_points)) {
    return need(result.points.size());
  }
  return result;
}

}  // namespace kiloservo::calib
