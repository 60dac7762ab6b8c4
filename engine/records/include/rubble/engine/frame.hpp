// The paper's regular frame generator (Sec. "Construction of the framed structures" and
// "Model Description"): columns, principal beams and slab grids of Euler-Bernoulli elements.
// The construction, the formulas and the choices made are documented in docs/scene-format.md.
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

#include "rubble/engine/scene.hpp"

namespace rubble {

// Cross sections and mesh of a frame, derived from FrameParams (what GenerateFrame builds).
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
};

// The geometry for `params` (no validation; call ValidateFrameParams first for user input).
FrameGeometry ComputeFrameGeometry(const FrameParams& params);

// Throws InputError unless every parameter is finite and in range: cells >= 1, L, H, alpha,
// lambda_*, delta_* > 0, beta, dead_load, live_load >= 0, 0 <= rho_* < 1, n_column,
// n_beam >= 0, the concrete valid, and at most kMaxFrameNodes nodes. Keys read "frame.alpha", ...
inline constexpr std::int64_t kMaxFrameNodes = 50'000'000;
void ValidateFrameParams(const FrameParams& params, std::string_view file);

// Fills scene.materials, sections, nodes (with classification, masses by Eq. (1) plus G_d,
// radii 0.45 x the shortest connected element, i.e. sphere diameters 90 % of it, base nodes
// clamped), elements and the live load Q as nodal loads; sets scene.frame = params. Replaces any
// structure and loads the scene had. Throws InputError on invalid params (file = source_path).
//
// Layout: node and element indices are deterministic. Nodes: the (nx+1)(ny+1) base nodes
// (j-major, i-minor), then for each storey s = 1..nz the interior nodes of its columns (column by
// column, bottom to top) followed by the floor grid at z = s H (y-major, x-minor). Elements: for
// each storey the column elements, then the floor's X-direction elements, then its Y-direction
// ones. Materials: one ("concrete"). Sections: 0 "column", 1 "beam", 2 "slab".
void GenerateFrame(const FrameParams& params, Scene& scene);

// Element indices of the column at grid position (i, j) (x = i L, y = j L; 0 <= i <= nx,
// 0 <= j <= ny) in storey `storey` (1..nz, spanning z in ((storey-1) H, storey H)), bottom to top.
// Found by kind, storey and position, so it works on a scene whose elements were edited (an
// already removed column gives an empty vector). Throws InputError when the scene has no frame
// or (i, j, storey) is outside it.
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
