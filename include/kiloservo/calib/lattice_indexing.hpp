// SPDX-License-Identifier: MIT
// Lattice indexing: which feature of the product's rectangular lattice each detected centre is.
//
// The two lattice vectors are found by voting over the vectors between near neighbours (the
// most supported, shortest non-parallel pair, Gauss-reduced to a primitive basis); indices then
// grow outwards from the centre nearest the image centre, each step predicted from an already
// indexed neighbour (one or two pitches away, so missing features do not cut the lattice), which
// follows a distorted lattice; a global affine fit finally rejects any centre that is not on it
// (a spurious blob). The lattice's x axis is the basis vector closer to the image's x axis,
// pointing to +x; its y axis makes a right-handed pair in image coordinates (y down) — so a
// calibration from it has rotation_deg in (-45°, 45°]. A single line of features (a strip that
// holds one row, a narrow view one column) is indexed along the axis it runs along — the lattice's
// x when it lies closer to the image's x axis — and the other axis is not seen.
//
// Set-up code: allocates, and reports too few centres as an Error.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "kiloservo/core/expected.hpp"
#include "kiloservo/core/vec2.hpp"

namespace kiloservo::calib {

struct LatticeIndex2 {
  std::int32_t i = 0;
  std::int32_t j = 0;
  friend constexpr bool operator==(LatticeIndex2, LatticeIndex2) = default;
};

struct IndexedPoint {
  Vec2 centre_px;
  LatticeIndex2 index;
};

struct LatticeIndexing {
  Vec2 axis_x_px;  // image vector of one pitch along the lattice's x (zero: not seen)
  Vec2 axis_y_px;  // along y (zero: not seen, a single row)
  std::vector<IndexedPoint> points;  // the centres on the lattice
  std::vector<Vec2> rejected_px;     // centres that are not (spurious blobs, duplicates)
  int columns = 0;                   // distinct i among `points`
  int rows = 0;                      // distinct j
};

struct LatticeIndexingOptions {
  double accept_fraction = 0.25;  // a centre belongs to a site within this × the shorter pitch
  int min_points = 4;
};

// `source` names the image in messages.
Expected<LatticeIndexing> index_lattice(std::span<const Vec2> centres_px, int width_px,
                                        int height_px, const std::string& source,
                                        const LatticeIndexingOptions& options = {});

}  // namespace kiloservo::calib
