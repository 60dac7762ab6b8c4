// The debris field of a run at one instant (meant for the last frame, the run at rest): where
// the rubble lies in plan, relative to the building's footprint (docs/analysis.md, "Debris
// field").
//
// Debris = the spheres of the fragments (FindFragments: components holding no support), the
// nodes left out of the fragments (the removed column) excluded. The standing structure is not
// debris, however damaged.
#pragma once

#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include "rubble/analysis/fragments.hpp"
#include "rubble/engine/run_file.hpp"

namespace rubble::analysis {

struct DebrisOptions {
  // Side of the square plan cells of the mass map [m]. When the debris extent would need more
  // than kMaxDebrisCells cells, the cell is doubled until it does not (DebrisGrid::cell says
  // which one was used).
  double cell = 0.5;
  // Checks the value; on failure writes one sentence to *error (when not null).
  bool IsValid(std::string* error) const;
};

inline constexpr long kMaxDebrisCells = 1'000'000;

// The margins [m] around the footprint of the exclusion-zone masses (DebrisField::mass_beyond).
inline constexpr double kDebrisMargins[] = {0.5, 1.0, 2.0, 5.0};
inline constexpr std::size_t kNumDebrisMargins = std::size(kDebrisMargins);

// The building's plan outline, an axis-aligned rectangle [x_min, x_max] x [y_min, y_max].
struct Footprint {
  double x_min = 0, y_min = 0, x_max = 0, y_max = 0;  // [m]
  // "frame": [0, x_nx] x [0, y_ny] of a generated frame, its outer column lines (cells_x L x
  // cells_y L when regular); "initial positions": the bounding rectangle of every node's initial
  // centre.
  std::string basis;
  // Horizontal distance from (x, y) to the rectangle; 0 inside and on its edges [m].
  double Distance(double x, double y) const;
};

// The footprint of `run` (see Footprint::basis). A run without nodes has the rectangle
// [0, 0] x [0, 0].
Footprint FindFootprint(const RunStatic& run);

// Debris mass per unit plan area on square cells. Cell (i, j) covers
// [origin_x + i cell, origin_x + (i + 1) cell) x [origin_y + j cell, origin_y + (j + 1) cell);
// its value is at mass_per_area[j * nx + i] (row-major, rows along y from origin_y). A sphere's
// whole mass goes to the cell of its centre (a centre on the grid's last edge goes to the last
// cell), so sum(mass_per_area) * cell^2 is the debris mass.
struct DebrisGrid {
  double origin_x = 0, origin_y = 0;  // [m], the corner of cell (0, 0)
  double cell = 0;                    // [m]
  int nx = 0, ny = 0;
  std::vector<double> mass_per_area;  // [kg/m^2], nx * ny
  double At(int i, int j) const { return mass_per_area[static_cast<std::size_t>(j) * nx + i]; }
  double MaxValue() const;
};

struct DebrisField {
  Footprint footprint;
  // Covers the footprint and every debris centre; its origin lies a whole number of cells
  // below and left of the footprint's corner (x_min, y_min), so the footprint's edges fall on
  // cell edges when its sides are multiples of the cell.
  DebrisGrid grid;
  double requested_cell = 0;  // DebrisOptions::cell [m]
  int spheres = 0;            // debris spheres
  double mass = 0;            // debris mass = M_F [kg]
  double total_mass = 0;      // M_tot [kg]
  // Debris whose centre lies outside the footprint (distance > 0).
  int spheres_outside = 0;
  double mass_outside = 0;  // [kg]
  // Largest horizontal distance of a debris sphere's centre outside the footprint [m]; 0 when
  // none lies outside. farthest_node: that sphere (-1 when none).
  double max_distance_outside = 0;
  int farthest_node = -1;
  // Debris mass whose centre lies farther than kDebrisMargins[k] outside the footprint [kg]:
  // what an exclusion zone of that width would have to hold.
  double mass_beyond[kNumDebrisMargins] = {};
  // Pile height: the highest point of the debris, max(z + r) over debris spheres [m]; NaN
  // without debris. pile_top_node: that sphere (-1 without debris).
  double pile_height = std::numeric_limits<double>::quiet_NaN();
  int pile_top_node = -1;
  // The same over the fragments at rest only (FragmentOptions::rest_speed): a frame that is not
  // quite at rest (a column still toppling) can have its pile top in a moving fragment. NaN and
  // -1 when no fragment is at rest.
  double rest_pile_height = std::numeric_limits<double>::quiet_NaN();
  int rest_pile_top_node = -1;
  // Fragments not at rest (FragmentOptions::rest_speed) and their mass: nonzero when the frame
  // analysed is not the run at rest, and the field is still changing.
  int moving_fragments = 0;
  double moving_mass = 0;  // [kg]
};

// The debris field of the frame whose node centres are `position`, from the fragments found at
// that frame. Throws InputError when sizes disagree or the options are invalid.
DebrisField ComputeDebrisField(const RunStatic& run, const std::vector<Vec3>& position,
                               const FragmentSet& fragments, const DebrisOptions& options = {});

}  // namespace rubble::analysis
