// The paper's frame generator (Sec. "Construction of the framed structures" and
// "Model Description"): columns, principal beams and slab grids of Euler-Bernoulli elements, on
// a regular grid of bays or an irregular one (per-bay widths, per-storey heights, setbacks).
// The construction, the formulas and the choices made are documented in docs/frame.md.
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

#include "rubble/engine/scene.hpp"

namespace rubble {

// Cross sections and mesh of a frame, derived from FrameParams (what GenerateFrame builds).
// Every member is sized by the paper's formulas from its own length: a storey's columns from the
// storey's height H_k, a beam span from its width w, a slab panel from its longer side. The
// scalars are those of the first storey, the first bay along x and the panel (0, 0): those of
// every member in a regular frame.
struct FrameGeometry {
  double h_c = 0, b_c = 0;      // column section: h_c = alpha lambda_c H, b_c = delta_c h_c [m]
  double h_b = 0, b_b = 0;      // beam section: h_b = alpha lambda_b L, b_b = delta_b h_b [m]
  double h_s = 0;               // slab thickness alpha lambda_s L [m]
  int n_column = 0;             // n_c: elements per column storey, round(H / h_c) unless overridden
  int n_beam = 0;               // n_b: elements per beam span and slab grid size, round(L / h_b)
  double L_c = 0;               // column element length H / n_c [m]
  double L_s = 0;               // beam and slab element length L / n_b [m]
  std::int64_t node_count = 0;  // nodes GenerateFrame makes
  std::int64_t element_count = 0;  // elements GenerateFrame makes
  // Per axis: bay widths (nx along x, ny along y) and storey heights (nz) [m]; the column lines
  // x_i = i L or the running sum of bays_x (nx + 1 entries, x_0 = 0), y_j, and the floor
  // levels z_k (nz + 1, z_0 = 0) [m]; elements per span of each bay (n_b of its width) and per
  // column of each storey (n_c of its height); the bays built in each storey (setbacks).
  std::vector<double> bay_x, bay_y, storey_height;
  std::vector<double> x, y, z;
  std::vector<int> n_beam_x, n_beam_y, n_column_storey;
  std::vector<FrameBlock> block;  // block[k - 1]: storey k's bays (all of them without setbacks)
};

// The geometry for `params` (no validation; call ValidateFrameParams first for user input).
FrameGeometry ComputeFrameGeometry(const FrameParams& params);

// True when `params` has no per-bay or per-storey list and no setback (cells of L x L x H).
bool IsRegularFrame(const FrameParams& params);

// The plan area bay_x[i] bay_y[j] of slab panel `panel` (NodeRecord::panel:
// (k - 1) nx ny + j nx + i) [m^2]; NaN for an id outside the frame.
double PanelArea(const FrameGeometry& geometry, int panel);

// Throws InputError unless every parameter is finite and in range: cells >= 1, L, H, alpha,
// lambda_*, delta_* > 0, beta, dead_load, live_load >= 0, 0 <= rho_* < 1, n_column,
// n_beam >= 0, the concrete valid, the per-bay and per-storey lists (when given) of cells_x,
// cells_y, storeys finite widths > 0, the setbacks above the ground storey, by increasing
// storey, each a non-empty block within the one below, and at most kMaxFrameNodes nodes. Keys
// read "frame.alpha", "frame.bays_x[1]", "frame.setback[0].lines_x", ...
inline constexpr std::int64_t kMaxFrameNodes = 50'000'000;
void ValidateFrameParams(const FrameParams& params, std::string_view file);

// Fills scene.materials, sections, nodes (with classification, masses by Eq. (1) plus G_d,
// radii 0.45 x the shortest connected element, i.e. sphere diameters 90 % of it, base nodes
// clamped), elements and the live load Q as nodal loads; sets scene.frame = params. Replaces any
// structure and loads the scene had. Throws InputError on invalid params (file = source_path).
//
// Layout: node and element indices are deterministic. Nodes: the (nx+1)(ny+1) base nodes
// (j-major, i-minor), then for each storey s = 1..nz the interior nodes of its columns (column by
// column, j-major, i-minor, bottom to top) followed by the floor grid at z = z_s (y-major,
// x-minor) over the storey's block of bays. Elements: for each storey the column elements, then
// the floor's X-direction elements, then its Y-direction ones. Materials: one ("concrete").
// Sections: the distinct column sections (by storey), then beam (bays along x, then y), then
// slab (by panel, X- then Y-direction elements); a regular frame has 0 "column", 1 "beam",
// 2 "slab".
void GenerateFrame(const FrameParams& params, Scene& scene);

// Element indices of the column at grid position (i, j) (x = x_i, y = y_j; 0 <= i <= nx,
// 0 <= j <= ny) in storey `storey` (1..nz, spanning z in (z_(storey-1), z_storey)), bottom to top.
// Found by kind, storey and position, so it works on a scene whose elements were edited (an
// already removed column, or one a setback left out, gives an empty vector). Throws InputError
// when the scene has no frame or (i, j, storey) is outside it.
std::vector<int> ColumnElements(const Scene& scene, int i, int j, int storey);

// Element indices of a principal beam span (BeamRef: floor `storey` in 1..nz; along x,
// 0 <= i < nx and 0 <= j <= ny; along y, 0 <= i <= nx and 0 <= j < ny), in order along it, and
// of a slab panel (PanelRef: 0 <= i < nx, 0 <= j < ny), by index. Found by kind, storey and
// position like ColumnElements; InputError outside the frame or without one.
std::vector<int> BeamElements(const Scene& scene, const BeamRef& beam);
std::vector<int> PanelElements(const Scene& scene, const PanelRef& panel);

// Node indices of the same column segment, bottom to top, both end joints included (n_c + 1
// nodes); the interior ones are [1, size - 1). Found by kind and position like ColumnElements.
std::vector<int> ColumnNodes(const Scene& scene, int i, int j, int storey);

}  // namespace rubble
