// The debris field: footprint, plan mass map, reach and pile height (see debris.hpp).
#include "rubble/analysis/debris.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "rubble/engine/frame.hpp"
#include "rubble/engine/scene.hpp"

namespace rubble::analysis {

bool DebrisOptions::IsValid(std::string* error) const {
  if (std::isfinite(cell) && cell > 0) return true;
  if (error) *error = "debris cell must be finite and > 0, got " + FormatNumber(cell);
  return false;
}

double Footprint::Distance(double x, double y) const {
  const double dx = std::max({x_min - x, 0.0, x - x_max});
  const double dy = std::max({y_min - y, 0.0, y - y_max});
  return std::hypot(dx, dy);
}

Footprint FindFootprint(const RunStatic& run) {
  Footprint f;
  if (run.has_frame) {
    f.basis = "frame";
    const FrameGeometry g = ComputeFrameGeometry(run.frame);
    f.x_max = g.x.back();
    f.y_max = g.y.back();
    return f;
  }
  f.basis = "initial positions";
  if (run.initial_position.empty()) return f;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  f.x_min = f.y_min = kInf;
  f.x_max = f.y_max = -kInf;
  for (const Vec3& x : run.initial_position) {
    f.x_min = std::min(f.x_min, x.x());
    f.x_max = std::max(f.x_max, x.x());
    f.y_min = std::min(f.y_min, x.y());
    f.y_max = std::max(f.y_max, x.y());
  }
  return f;
}

double DebrisGrid::MaxValue() const {
  double m = 0;
  for (double v : mass_per_area) m = std::max(m, v);
  return m;
}

namespace {

// Index of the cell holding coordinate x on an axis of n cells from `origin`.
int CellIndex(double x, double origin, double cell, int n) {
  const double k = std::floor((x - origin) / cell);
  return static_cast<int>(std::clamp(k, 0.0, static_cast<double>(n - 1)));
}

}  // namespace

DebrisField ComputeDebrisField(const RunStatic& run, const std::vector<Vec3>& position,
                               const FragmentSet& fragments, const DebrisOptions& options) {
  const std::size_t n = run.NumNodes();
  if (position.size() != n || fragments.fragment_of_node.size() != n || run.radius.size() != n ||
      run.mass.size() != n) {
    throw InputError("ComputeDebrisField: per-node arrays disagree in size (" + std::to_string(n) +
                     " nodes)");
  }
  std::string error;
  if (!options.IsValid(&error)) throw InputError("ComputeDebrisField: " + error);

  DebrisField d;
  d.footprint = FindFootprint(run);
  d.requested_cell = options.cell;
  d.total_mass = fragments.total_mass;

  // Extent of the footprint and of the debris centres; reach and pile height.
  const Footprint& fp = d.footprint;
  double lo_x = fp.x_min, lo_y = fp.y_min, hi_x = fp.x_max, hi_y = fp.y_max;
  for (std::size_t i = 0; i < n; ++i) {
    if (fragments.fragment_of_node[i] < 0) continue;
    const Vec3& x = position[i];
    if (!x.allFinite()) {
      throw InputError("ComputeDebrisField: node " + std::to_string(i) + ": position not finite");
    }
    ++d.spheres;
    d.mass += run.mass[i];
    lo_x = std::min(lo_x, x.x());
    lo_y = std::min(lo_y, x.y());
    hi_x = std::max(hi_x, x.x());
    hi_y = std::max(hi_y, x.y());
    const double distance = fp.Distance(x.x(), x.y());
    if (distance > 0) {
      ++d.spheres_outside;
      d.mass_outside += run.mass[i];
      if (distance > d.max_distance_outside) {
        d.max_distance_outside = distance;
        d.farthest_node = static_cast<int>(i);
      }
      for (std::size_t k = 0; k < kNumDebrisMargins; ++k) {
        if (distance > kDebrisMargins[k]) d.mass_beyond[k] += run.mass[i];
      }
    }
    const double top = x.z() + run.radius[i];
    if (d.pile_top_node < 0 || top > d.pile_height) {
      d.pile_height = top;
      d.pile_top_node = static_cast<int>(i);
    }
    const Fragment& f =
        fragments.fragments[static_cast<std::size_t>(fragments.fragment_of_node[i])];
    if (f.at_rest && (d.rest_pile_top_node < 0 || top > d.rest_pile_height)) {
      d.rest_pile_height = top;
      d.rest_pile_top_node = static_cast<int>(i);
    }
  }
  for (const Fragment& f : fragments.fragments) {
    if (f.at_rest) continue;
    ++d.moving_fragments;
    d.moving_mass += f.mass;
  }

  // The grid: whole cells out from the footprint's corner, doubled until it fits the limit.
  DebrisGrid& g = d.grid;
  g.cell = options.cell;
  for (;;) {
    const double below_x = std::ceil((fp.x_min - lo_x) / g.cell);
    const double below_y = std::ceil((fp.y_min - lo_y) / g.cell);
    g.origin_x = fp.x_min - below_x * g.cell;
    g.origin_y = fp.y_min - below_y * g.cell;
    const double cells_x = std::max(1.0, std::ceil((hi_x - g.origin_x) / g.cell));
    const double cells_y = std::max(1.0, std::ceil((hi_y - g.origin_y) / g.cell));
    if (cells_x * cells_y <= static_cast<double>(kMaxDebrisCells)) {
      g.nx = static_cast<int>(cells_x);
      g.ny = static_cast<int>(cells_y);
      break;
    }
    g.cell *= 2;
  }
  g.mass_per_area.assign(static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny), 0.0);
  const double area = g.cell * g.cell;
  for (std::size_t i = 0; i < n; ++i) {
    if (fragments.fragment_of_node[i] < 0) continue;
    const int cx = CellIndex(position[i].x(), g.origin_x, g.cell, g.nx);
    const int cy = CellIndex(position[i].y(), g.origin_y, g.cell, g.ny);
    g.mass_per_area[static_cast<std::size_t>(cy) * static_cast<std::size_t>(g.nx) +
                    static_cast<std::size_t>(cx)] += run.mass[i] / area;
  }
  return d;
}

}  // namespace rubble::analysis
