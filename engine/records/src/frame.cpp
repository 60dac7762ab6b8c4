// The paper's frame: columns, principal beams and slab grids, regular or irregular (docs/frame.md).
#include "rubble/engine/frame.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <limits>
#include <string>

namespace rubble {
namespace {

// Sphere radius as a fraction of the shortest connected element (diameter 90 %).
constexpr double kRadiusFraction = 0.45;
// Fraction of the reinforcement in tension in bending (paper, Eq. BY).
constexpr double kColumnTensionFraction = 3.0 / 8.0;
constexpr double kBeamTensionFraction = 0.5;
// Position tolerance of the column look-ups, relative to the cell size.
constexpr double kLookupTolerance = 1e-6;

[[noreturn]] void Fail(std::string_view file, std::string_view key, std::string_view value,
                       std::string_view what) {
  throw InputError(InputErrorMessage(file, key, value, what));
}

// Elements per member: round(span / h), at least 1, unless overridden.
int MeshCount(int override_count, double span, double h) {
  if (override_count > 0) return override_count;
  const double n = std::round(span / h);
  if (!(n >= 1.0)) return 1;
  return n > 1e9 ? 1'000'000'000 : static_cast<int>(n);
}

// Products and sums of mesh counts, saturated at the int64 maximum: an absurd mesh (alpha ~ 0)
// must reach the size check in ValidateFrameParams, not overflow on the way.
std::int64_t SatMul(std::int64_t a, std::int64_t b) {
  std::int64_t r;
  return __builtin_mul_overflow(a, b, &r) ? std::numeric_limits<std::int64_t>::max() : r;
}
std::int64_t SatAdd(std::int64_t a, std::int64_t b) {
  std::int64_t r;
  return __builtin_add_overflow(a, b, &r) ? std::numeric_limits<std::int64_t>::max() : r;
}

// Section with the paper's hypothesis I_eta = I_xi: both bending inertias b h^3 / 12.
Section FrameSection(const char* name, double b, double h, double rho_s, double t_s) {
  Section s = RectangleSection(name, b, h);
  s.Iz = s.Iy;
  s.rho_s = rho_s;
  s.t_s = t_s;
  return s;
}

// "[a, b, c]".
std::string IntList(std::initializer_list<int> values) {
  std::string out = "[";
  for (int v : values) {
    if (out.size() > 1) out += ", ";
    out += std::to_string(v);
  }
  out += ']';
  return out;
}

}  // namespace

FrameGeometry ComputeFrameGeometry(const FrameParams& p) {
  FrameGeometry g;
  const int nx = std::max(p.cells_x, 0), ny = std::max(p.cells_y, 0), nz = std::max(p.storeys, 0);
  // Widths, lines and mesh counts per axis: x_i = i L exactly on a uniform axis.
  const auto axis = [](const std::vector<double>& list, int n, double uniform,
                       std::vector<double>& width, std::vector<double>& line) {
    width.assign(static_cast<std::size_t>(n), uniform);
    line.assign(static_cast<std::size_t>(n) + 1, 0.0);
    const bool given = list.size() == static_cast<std::size_t>(n);
    for (int i = 0; i < n; ++i) {
      if (given) width[i] = list[i];
      line[i + 1] = given ? line[i] + width[i] : (i + 1) * uniform;
    }
  };
  axis(p.bays_x, nx, p.L, g.bay_x, g.x);
  axis(p.bays_y, ny, p.L, g.bay_y, g.y);
  axis(p.storey_heights, nz, p.H, g.storey_height, g.z);
  const auto beam_count = [&](double w) {
    return MeshCount(p.n_beam, w, p.alpha * p.lambda_b * w);
  };
  for (double w : g.bay_x) g.n_beam_x.push_back(beam_count(w));
  for (double w : g.bay_y) g.n_beam_y.push_back(beam_count(w));
  for (double h : g.storey_height) {
    g.n_column_storey.push_back(MeshCount(p.n_column, h, p.alpha * p.lambda_c * h));
  }
  const double H1 = nz > 0 ? g.storey_height[0] : p.H;
  const double L1 = nx > 0 ? g.bay_x[0] : p.L;
  const double Ly1 = ny > 0 ? g.bay_y[0] : p.L;
  g.h_c = p.alpha * p.lambda_c * H1;
  g.b_c = p.delta_c * g.h_c;
  g.h_b = p.alpha * p.lambda_b * L1;
  g.b_b = p.delta_b * g.h_b;
  g.h_s = p.alpha * p.lambda_s * std::max(L1, Ly1);
  g.n_column = nz > 0 ? g.n_column_storey[0] : MeshCount(p.n_column, p.H, g.h_c);
  g.n_beam = nx > 0 ? g.n_beam_x[0] : MeshCount(p.n_beam, p.L, g.h_b);
  g.L_c = H1 / g.n_column;
  g.L_s = L1 / g.n_beam;
  // Each storey's block: the whole plan, then each setback's from its storey up.
  g.block.assign(static_cast<std::size_t>(nz), FrameBlock{0, nx, 0, ny});
  for (std::size_t s = 0; s < p.setbacks.size(); ++s) {
    const int end = s + 1 < p.setbacks.size() ? p.setbacks[s + 1].from_storey : nz + 1;
    for (int k = std::max(p.setbacks[s].from_storey, 1); k <= nz && k < end; ++k) {
      g.block[k - 1] = p.setbacks[s].block;
    }
  }
  // Counts per storey: its columns' interior nodes and elements, its floor grid (grid lines of
  // bays [b0, b1) from running sums of the per-bay counts, so O(1) per storey).
  const auto running = [](const std::vector<int>& counts) {
    std::vector<std::int64_t> sum(counts.size() + 1, 0);
    for (std::size_t i = 0; i < counts.size(); ++i) sum[i + 1] = SatAdd(sum[i], counts[i]);
    return sum;
  };
  const std::vector<std::int64_t> sum_x = running(g.n_beam_x), sum_y = running(g.n_beam_y);
  const auto grid_lines = [](const std::vector<std::int64_t>& sum, int b0, int b1) {
    const auto last = static_cast<int>(sum.size()) - 1;
    b0 = std::clamp(b0, 0, last);
    b1 = std::clamp(b1, b0, last);
    return SatAdd(1, sum[b1] - sum[b0]);
  };
  g.node_count = (static_cast<std::int64_t>(nx) + 1) * (ny + 1);
  g.element_count = 0;
  for (int k = 1; k <= nz; ++k) {
    const FrameBlock& b = g.block[k - 1];
    const std::int64_t columns =
        (static_cast<std::int64_t>(b.i1) - b.i0 + 1) * (static_cast<std::int64_t>(b.j1) - b.j0 + 1);
    const std::int64_t nc = g.n_column_storey[k - 1];
    const std::int64_t gx = grid_lines(sum_x, b.i0, b.i1);
    const std::int64_t gy = grid_lines(sum_y, b.j0, b.j1);
    g.node_count = SatAdd(g.node_count, SatAdd(SatMul(columns, nc - 1), SatMul(gx, gy)));
    g.element_count =
        SatAdd(g.element_count,
               SatAdd(SatMul(columns, nc), SatAdd(SatMul(gy, gx - 1), SatMul(gx, gy - 1))));
  }
  return g;
}

bool IsRegularFrame(const FrameParams& p) {
  return p.bays_x.empty() && p.bays_y.empty() && p.storey_heights.empty() && p.setbacks.empty();
}

double PanelArea(const FrameGeometry& g, int panel) {
  const auto nx = static_cast<int>(g.bay_x.size()), ny = static_cast<int>(g.bay_y.size());
  const auto nz = static_cast<int>(g.storey_height.size());
  if (panel < 0 || nx < 1 || ny < 1 || panel / (nx * ny) >= nz) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  const int in_floor = panel % (nx * ny);
  return g.bay_x[in_floor % nx] * g.bay_y[in_floor / nx];
}

void ValidateFrameParams(const FrameParams& p, std::string_view file) {
  const std::string cells = IntList({p.cells_x, p.cells_y, p.storeys});
  if (p.cells_x < 1 || p.cells_y < 1 || p.storeys < 1) {
    Fail(file, "frame.cells", cells, "every cell count must be >= 1");
  }
  enum class Range { kPositive, kNonNegative, kRatio };
  struct Field {
    const char* key;
    double value;
    Range range;
  };
  const Field fields[] = {
      {"frame.L", p.L, Range::kPositive},
      {"frame.H", p.H, Range::kPositive},
      {"frame.alpha", p.alpha, Range::kPositive},
      {"frame.beta", p.beta, Range::kNonNegative},
      {"frame.lambda_c", p.lambda_c, Range::kPositive},
      {"frame.lambda_b", p.lambda_b, Range::kPositive},
      {"frame.lambda_s", p.lambda_s, Range::kPositive},
      {"frame.delta_c", p.delta_c, Range::kPositive},
      {"frame.delta_b", p.delta_b, Range::kPositive},
      {"frame.rho_c", p.rho_c, Range::kRatio},
      {"frame.rho_b", p.rho_b, Range::kRatio},
      {"frame.rho_s", p.rho_s, Range::kRatio},
      {"frame.dead_load", p.dead_load, Range::kNonNegative},
      {"frame.live_load", p.live_load, Range::kNonNegative},
  };
  for (const Field& f : fields) {
    const std::string value = FormatNumber(f.value);
    if (!std::isfinite(f.value)) Fail(file, f.key, value, "must be finite");
    switch (f.range) {
      case Range::kPositive:
        if (f.value <= 0.0) Fail(file, f.key, value, "must be > 0");
        break;
      case Range::kNonNegative:
        if (f.value < 0.0) Fail(file, f.key, value, "must be >= 0");
        break;
      case Range::kRatio:
        if (f.value < 0.0 || f.value >= 1.0) Fail(file, f.key, value, "must be in [0, 1)");
        break;
    }
  }
  if (p.n_column < 0) {
    Fail(file, "frame.n_column", std::to_string(p.n_column), "must be >= 1 (or 0 = automatic)");
  }
  if (p.n_beam < 0) {
    Fail(file, "frame.n_beam", std::to_string(p.n_beam), "must be >= 1 (or 0 = automatic)");
  }
  ValidateMaterial(p.concrete, file, "frame.concrete");
  // Per-bay widths and per-storey heights: one per bay (storey), each finite and > 0.
  const struct {
    const char* key;
    const std::vector<double>& list;
    int count;
    const char* count_name;
  } lists[] = {{"frame.bays_x", p.bays_x, p.cells_x, "cells_x"},
               {"frame.bays_y", p.bays_y, p.cells_y, "cells_y"},
               {"frame.storeys", p.storey_heights, p.storeys, "storeys"}};
  for (const auto& l : lists) {
    if (l.list.empty()) continue;
    if (l.list.size() != static_cast<std::size_t>(l.count)) {
      Fail(file, l.key, std::to_string(l.list.size()) + " entries",
           std::string("must have one entry per bay or storey (") + l.count_name + " = " +
               std::to_string(l.count) + ")");
    }
    for (std::size_t k = 0; k < l.list.size(); ++k) {
      const std::string key = std::string(l.key) + "[" + std::to_string(k) + "]";
      if (!std::isfinite(l.list[k])) Fail(file, key, FormatNumber(l.list[k]), "must be finite");
      if (l.list[k] <= 0.0) Fail(file, key, FormatNumber(l.list[k]), "must be > 0");
    }
  }
  // Setbacks: above the ground storey, by increasing storey, each block non-empty and within the
  // block below.
  FrameBlock below{0, p.cells_x, 0, p.cells_y};
  int previous_storey = 1;
  for (std::size_t k = 0; k < p.setbacks.size(); ++k) {
    const FrameSetback& sb = p.setbacks[k];
    const std::string key = "frame.setback[" + std::to_string(k) + "]";
    if (sb.from_storey <= previous_storey || sb.from_storey > p.storeys) {
      Fail(file, key + ".from_storey", std::to_string(sb.from_storey),
           "must be in " + std::to_string(previous_storey + 1) + ".." + std::to_string(p.storeys) +
               (k == 0 ? " (above the ground storey)" : " (above the previous setback's storey)"));
    }
    previous_storey = sb.from_storey;
    const FrameBlock& b = sb.block;
    const struct {
      const char* name;
      int lo, hi, below_lo, below_hi;
    } sides[] = {{"lines_x", b.i0, b.i1, below.i0, below.i1},
                 {"lines_y", b.j0, b.j1, below.j0, below.j1}};
    for (const auto& side : sides) {
      const std::string value = IntList({side.lo, side.hi});
      if (side.lo >= side.hi) {
        Fail(file, key + "." + side.name, value,
             "an empty block (the first line must be < the last)");
      }
      if (side.lo < side.below_lo || side.hi > side.below_hi) {
        Fail(file, key + "." + side.name, value,
             "not within the storey below (column lines " + std::to_string(side.below_lo) + ".." +
                 std::to_string(side.below_hi) + ")");
      }
    }
    below = b;
  }
  // Mesh size: guard the int32 indices and the memory before building anything. A regular frame
  // in closed form; otherwise each storey's columns and floor, once the plan is known to be small
  // enough for the per-bay lists (its base nodes and four joints per storey within the limit).
  double nodes_estimate = 0;
  if (IsRegularFrame(p)) {
    const double nc = MeshCount(p.n_column, p.H, p.alpha * p.lambda_c * p.H);
    const double nb = MeshCount(p.n_beam, p.L, p.alpha * p.lambda_b * p.L);
    nodes_estimate = (p.cells_x + 1.0) * (p.cells_y + 1.0) * p.storeys * (nc + 1.0) +
                     p.storeys * (p.cells_x * nb + 1.0) * (p.cells_y * nb + 1.0);
  } else {
    nodes_estimate = (p.cells_x + 1.0) * (p.cells_y + 1.0) + 4.0 * p.storeys;
    if (nodes_estimate <= static_cast<double>(kMaxFrameNodes)) {
      const FrameGeometry g = ComputeFrameGeometry(p);
      nodes_estimate = static_cast<double>(g.node_count);
    }
  }
  if (nodes_estimate > static_cast<double>(kMaxFrameNodes)) {
    Fail(file, "frame", "alpha = " + FormatNumber(p.alpha) + ", cells = " + cells,
         "the frame would have about " + FormatNumber(std::round(nodes_estimate)) +
             " nodes, more than the limit " + std::to_string(kMaxFrameNodes) +
             " (raise alpha, or set n_column / n_beam)");
  }
}

namespace {

// One axis of a floor grid over the bays [b0, b1): the grid lines' coordinates, the column line
// each is on (-1 between), for each segment [g, g + 1) its bay and length, and the grid line of
// each column line (-1 outside [b0, b1]).
struct GridAxis {
  std::vector<double> coord;
  std::vector<int> line;
  std::vector<int> bay;
  std::vector<double> spacing;
  std::vector<int> grid_of_line;
};

GridAxis MakeGridAxis(const std::vector<double>& lines, const std::vector<double>& widths,
                      const std::vector<int>& counts, int b0, int b1) {
  GridAxis a;
  a.grid_of_line.assign(lines.size(), -1);
  for (int i = b0; i < b1; ++i) {
    const double spacing = widths[i] / counts[i];
    a.grid_of_line[i] = static_cast<int>(a.coord.size());
    for (int k = 0; k < counts[i]; ++k) {
      a.coord.push_back(lines[i] + k * spacing);
      a.line.push_back(k == 0 ? i : -1);
      a.bay.push_back(i);
      a.spacing.push_back(spacing);
    }
  }
  a.grid_of_line[b1] = static_cast<int>(a.coord.size());
  a.coord.push_back(lines[b1]);
  a.line.push_back(b1);
  return a;
}

}  // namespace

void GenerateFrame(const FrameParams& p, Scene& scene) {
  ValidateFrameParams(p, scene.source_path);
  const FrameGeometry g = ComputeFrameGeometry(p);
  const int nx = p.cells_x, ny = p.cells_y, nz = p.storeys;
  const int line_count = (nx + 1) * (ny + 1);  // column lines, j-major

  scene.materials.assign(1, p.concrete);
  if (scene.materials[0].name.empty()) scene.materials[0].name = "concrete";
  const double density = p.concrete.density;
  // Sections, each distinct one once: columns by storey, beams by bay (x, then y), slabs by
  // panel (X-, then Y-direction elements). A regular frame gets exactly column, beam, slab.
  scene.sections.clear();
  const auto add_section = [&](const char* name, double b, double h, double rho, double t_s) {
    for (std::size_t k = 0; k < scene.sections.size(); ++k) {
      const Section& s = scene.sections[k];
      if (s.name == name && s.b == b && s.h == h) return static_cast<int>(k);
    }
    scene.sections.push_back(FrameSection(name, b, h, rho, t_s));
    return static_cast<int>(scene.sections.size() - 1);
  };
  std::vector<int> column_section(nz), beam_section_x(nx), beam_section_y(ny);
  for (int k = 0; k < nz; ++k) {
    const double h = p.alpha * p.lambda_c * g.storey_height[k];
    column_section[k] = add_section("column", p.delta_c * h, h, p.rho_c, kColumnTensionFraction);
  }
  for (int axis = 0; axis < 2; ++axis) {
    const std::vector<double>& widths = axis == 0 ? g.bay_x : g.bay_y;
    std::vector<int>& out = axis == 0 ? beam_section_x : beam_section_y;
    for (std::size_t i = 0; i < widths.size(); ++i) {
      const double h = p.alpha * p.lambda_b * widths[i];
      out[i] = add_section("beam", p.delta_b * h, h, p.rho_b, kBeamTensionFraction);
    }
  }
  // Panel (i, j): thickness from its longer side; a slab element's width is the grid spacing
  // across it.
  std::vector<double> slab_thickness(static_cast<std::size_t>(nx) * ny);
  std::vector<int> slab_section_x(slab_thickness.size()), slab_section_y(slab_thickness.size());
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const std::size_t c = static_cast<std::size_t>(j) * nx + i;
      slab_thickness[c] = p.alpha * p.lambda_s * std::max(g.bay_x[i], g.bay_y[j]);
      slab_section_x[c] = add_section("slab", g.bay_y[j] / g.n_beam_y[j], slab_thickness[c],
                                      p.rho_s, kBeamTensionFraction);
      slab_section_y[c] = add_section("slab", g.bay_x[i] / g.n_beam_x[i], slab_thickness[c],
                                      p.rho_s, kBeamTensionFraction);
    }
  }

  scene.nodes.clear();
  scene.elements.clear();
  scene.loads.clear();
  scene.nodes.reserve(static_cast<std::size_t>(g.node_count));
  scene.elements.reserve(static_cast<std::size_t>(g.element_count));
  std::vector<double> shortest;  // shortest connected element per node
  std::vector<double> mass;      // Eq. (1) plus G_d
  std::vector<double> area;      // tributary floor area
  shortest.reserve(scene.nodes.capacity());
  mass.reserve(scene.nodes.capacity());
  area.reserve(scene.nodes.capacity());

  auto add_node = [&](const Vec3& x, MemberKind kind, int storey, int panel) {
    NodeRecord n;
    n.id = static_cast<std::int64_t>(scene.nodes.size());
    n.x = x;
    n.kind = kind;
    n.storey = storey;
    n.panel = panel;
    scene.nodes.push_back(n);
    shortest.push_back(kInf);
    mass.push_back(0.0);
    area.push_back(0.0);
    return static_cast<int>(scene.nodes.size() - 1);
  };
  // Column and beam elements lump half their mass on each end. Slab elements carry none with
  // slab_mass = "portions" (the slab is lumped by portions below, or the two grid directions
  // would count it twice); with "elements" they lump half theirs too, as Eq. (1) reads.
  auto add_element = [&](int n0, int n1, int section, MemberKind kind, int storey, double length,
                         bool lump_mass) {
    ElementRecord e;
    e.n0 = n0;
    e.n1 = n1;
    e.material = 0;
    e.section = section;
    e.kind = kind;
    e.storey = storey;
    scene.elements.push_back(e);
    for (int n : {n0, n1}) {
      shortest[n] = std::min(shortest[n], length);
      if (lump_mass) mass[n] += 0.5 * density * scene.sections[section].A * length;
    }
  };

  // Base nodes, clamped to the ground; below[c] is then the top node of column line c so far.
  std::vector<int> below(line_count);
  for (int j = 0; j <= ny; ++j) {
    for (int i = 0; i <= nx; ++i) {
      const int n = add_node(Vec3(g.x[i], g.y[j], 0.0), MemberKind::kColumn, 0, -1);
      scene.nodes[n].support = Support::kClamped;
      below[j * (nx + 1) + i] = n;
    }
  }

  std::vector<std::vector<int>> column_nodes(line_count);
  std::vector<int> floor;
  const bool slab_elements_mass = p.slab_mass == SlabMass::kElements;
  for (int s = 1; s <= nz; ++s) {
    const FrameBlock& b = g.block[s - 1];
    const double z0 = g.z[s - 1];
    const int nc = g.n_column_storey[s - 1];
    const double L_c = g.storey_height[s - 1] / nc;
    // Interior nodes of this storey's columns.
    for (int j = b.j0; j <= b.j1; ++j) {
      for (int i = b.i0; i <= b.i1; ++i) {
        const int c = j * (nx + 1) + i;
        const Vec3 base = scene.nodes[below[c]].x;
        column_nodes[c].assign(1, below[c]);
        for (int k = 1; k < nc; ++k) {
          column_nodes[c].push_back(
              add_node(Vec3(base.x(), base.y(), z0 + k * L_c), MemberKind::kColumn, s, -1));
        }
      }
    }
    // Floor grid at z = z_s over the storey's block.
    const GridAxis ax = MakeGridAxis(g.x, g.bay_x, g.n_beam_x, b.i0, b.i1);
    const GridAxis ay = MakeGridAxis(g.y, g.bay_y, g.n_beam_y, b.j0, b.j1);
    const int gx_count = static_cast<int>(ax.coord.size());
    const int gy_count = static_cast<int>(ay.coord.size());
    floor.assign(static_cast<std::size_t>(gx_count) * gy_count, -1);
    for (int gy = 0; gy < gy_count; ++gy) {
      for (int gx = 0; gx < gx_count; ++gx) {
        const bool on_x_line = ay.line[gy] >= 0, on_y_line = ax.line[gx] >= 0;
        MemberKind kind = MemberKind::kSlab;
        int panel = -1;
        if (on_x_line && on_y_line) {
          kind = MemberKind::kColumn;
        } else if (on_x_line || on_y_line) {
          kind = MemberKind::kBeam;
        } else {
          panel = (s - 1) * nx * ny + ay.bay[gy] * nx + ax.bay[gx];
        }
        floor[static_cast<std::size_t>(gy) * gx_count + gx] =
            add_node(Vec3(ax.coord[gx], ay.coord[gy], g.z[s]), kind, s, panel);
      }
    }
    auto floor_node = [&](int gx, int gy) {
      return floor[static_cast<std::size_t>(gy) * gx_count + gx];
    };
    // Column elements, bottom to top, ending at the floor joint.
    for (int j = b.j0; j <= b.j1; ++j) {
      for (int i = b.i0; i <= b.i1; ++i) {
        const int c = j * (nx + 1) + i;
        column_nodes[c].push_back(floor_node(ax.grid_of_line[i], ay.grid_of_line[j]));
        for (int k = 0; k < nc; ++k) {
          add_element(column_nodes[c][k], column_nodes[c][k + 1], column_section[s - 1],
                      MemberKind::kColumn, s, L_c, true);
        }
        below[c] = column_nodes[c].back();
      }
    }
    // The slab section of the panel of segment (gx, gy) (bays of the segments to the +x / +y).
    const auto panel_of = [&](int gx, int gy) {
      return static_cast<std::size_t>(ay.bay[gy]) * nx + ax.bay[gx];
    };
    // X-direction elements: beams on the column lines y = y_j, slab elements between.
    for (int gy = 0; gy < gy_count; ++gy) {
      const bool beam = ay.line[gy] >= 0;
      for (int gx = 0; gx + 1 < gx_count; ++gx) {
        const int sec = beam ? beam_section_x[ax.bay[gx]] : slab_section_x[panel_of(gx, gy)];
        add_element(floor_node(gx, gy), floor_node(gx + 1, gy), sec,
                    beam ? MemberKind::kBeam : MemberKind::kSlab, s, ax.spacing[gx],
                    beam || slab_elements_mass);
      }
    }
    // Y-direction elements.
    for (int gx = 0; gx < gx_count; ++gx) {
      const bool beam = ax.line[gx] >= 0;
      for (int gy = 0; gy + 1 < gy_count; ++gy) {
        const int sec = beam ? beam_section_y[ay.bay[gy]] : slab_section_y[panel_of(gx, gy)];
        add_element(floor_node(gx, gy), floor_node(gx, gy + 1), sec,
                    beam ? MemberKind::kBeam : MemberKind::kSlab, s, ay.spacing[gy],
                    beam || slab_elements_mass);
      }
    }
    // Slab portions (grid cell x thickness) and the floor's tributary areas: a quarter to each
    // corner.
    for (int gy = 0; gy + 1 < gy_count; ++gy) {
      for (int gx = 0; gx + 1 < gx_count; ++gx) {
        const double sx = ax.spacing[gx], sy = ay.spacing[gy];
        const double portion_mass =
            slab_elements_mass ? 0.0 : density * sx * sy * slab_thickness[panel_of(gx, gy)];
        const double cell_area = sx * sy;
        for (int n : {floor_node(gx, gy), floor_node(gx + 1, gy), floor_node(gx, gy + 1),
                      floor_node(gx + 1, gy + 1)}) {
          mass[n] += 0.25 * portion_mass;
          area[n] += 0.25 * cell_area;
        }
      }
    }
  }

  for (std::size_t n = 0; n < scene.nodes.size(); ++n) {
    NodeRecord& node = scene.nodes[n];
    node.mass = mass[n] + p.dead_load * area[n];
    node.radius = kRadiusFraction * shortest[n];
    if (p.live_load > 0.0 && area[n] > 0.0) {
      LoadRecord load;
      load.node = static_cast<std::int32_t>(n);
      load.force = Vec3(0.0, 0.0, -p.live_load * area[n]);
      scene.loads.push_back(load);
    }
  }
  scene.frame = p;
}

namespace {

void CheckColumnQuery(const Scene& scene, int i, int j, int storey) {
  if (!scene.frame) {
    Fail(scene.source_path, "column", "", "the scene was not made by the frame generator");
  }
  const FrameParams& p = *scene.frame;
  if (i < 0 || i > p.cells_x || j < 0 || j > p.cells_y || storey < 1 || storey > p.storeys) {
    Fail(scene.source_path, "column", IntList({i, j, storey}),
         "outside the frame (i in 0.." + std::to_string(p.cells_x) + ", j in 0.." +
             std::to_string(p.cells_y) + ", storey in 1.." + std::to_string(p.storeys) + ")");
  }
}

// A beam span or slab panel query: a frame, and (i, j, storey) in [0, ni) x [0, nj) x [1, nz].
void CheckFloorQuery(const Scene& scene, const char* what, int i, int j, int storey, int ni,
                     int nj) {
  if (!scene.frame) {
    Fail(scene.source_path, what, "", "the scene was not made by the frame generator");
  }
  const FrameParams& p = *scene.frame;
  if (i < 0 || i >= ni || j < 0 || j >= nj || storey < 1 || storey > p.storeys) {
    Fail(scene.source_path, what, IntList({i, j, storey}),
         "outside the frame (i in 0.." + std::to_string(ni - 1) + ", j in 0.." +
             std::to_string(nj - 1) + ", storey in 1.." + std::to_string(p.storeys) + ")");
  }
}

// The smallest bay width or storey height: the scale of the look-ups' position tolerance.
double Smallest(const std::vector<double>& a, const std::vector<double>& b) {
  double m = kInf;
  for (double w : a) m = std::min(m, w);
  for (double w : b) m = std::min(m, w);
  return m;
}

bool OnColumnLine(const Vec3& x, const FrameGeometry& g, int i, int j) {
  const double tol = kLookupTolerance * Smallest(g.bay_x, g.bay_y);
  return std::abs(x.x() - g.x[i]) <= tol && std::abs(x.y() - g.y[j]) <= tol;
}

}  // namespace

std::vector<int> ColumnElements(const Scene& scene, int i, int j, int storey) {
  CheckColumnQuery(scene, i, j, storey);
  const FrameGeometry g = ComputeFrameGeometry(*scene.frame);
  std::vector<std::pair<double, int>> found;
  for (std::size_t e = 0; e < scene.elements.size(); ++e) {
    const ElementRecord& el = scene.elements[e];
    if (el.kind != MemberKind::kColumn || el.storey != storey) continue;
    const Vec3& a = scene.nodes[el.n0].x;
    const Vec3& b = scene.nodes[el.n1].x;
    if (OnColumnLine(a, g, i, j) && OnColumnLine(b, g, i, j)) {
      found.emplace_back(std::min(a.z(), b.z()), static_cast<int>(e));
    }
  }
  std::sort(found.begin(), found.end());
  std::vector<int> result;
  result.reserve(found.size());
  for (const auto& f : found) result.push_back(f.second);
  return result;
}

std::vector<int> BeamElements(const Scene& scene, const BeamRef& beam) {
  const bool along_x = beam.axis == BeamRef::Axis::kX;
  const FrameParams* f = scene.frame ? &*scene.frame : nullptr;
  CheckFloorQuery(scene, along_x ? "beam x" : "beam y", beam.i, beam.j, beam.storey,
                  f ? f->cells_x + (along_x ? 0 : 1) : 0, f ? f->cells_y + (along_x ? 1 : 0) : 0);
  const FrameGeometry g = ComputeFrameGeometry(*scene.frame);
  const double tol = kLookupTolerance * Smallest(g.bay_x, g.bay_y);
  const int a = along_x ? 0 : 1, b = along_x ? 1 : 0;  // along the span, across it
  const std::vector<double>& along = along_x ? g.x : g.y;
  const int k = along_x ? beam.i : beam.j;
  const double start = along[k], end = along[k + 1];
  const double line = along_x ? g.y[beam.j] : g.x[beam.i];
  const auto on_span = [&](const Vec3& x) {
    return std::abs(x[b] - line) <= tol && x[a] >= start - tol && x[a] <= end + tol;
  };
  std::vector<std::pair<double, int>> found;
  for (std::size_t e = 0; e < scene.elements.size(); ++e) {
    const ElementRecord& el = scene.elements[e];
    if (el.kind != MemberKind::kBeam || el.storey != beam.storey) continue;
    const Vec3& x0 = scene.nodes[el.n0].x;
    const Vec3& x1 = scene.nodes[el.n1].x;
    if (on_span(x0) && on_span(x1)) found.emplace_back(std::min(x0[a], x1[a]), static_cast<int>(e));
  }
  std::sort(found.begin(), found.end());
  std::vector<int> result;
  result.reserve(found.size());
  for (const auto& item : found) result.push_back(item.second);
  return result;
}

std::vector<int> PanelElements(const Scene& scene, const PanelRef& panel) {
  const FrameParams* f = scene.frame ? &*scene.frame : nullptr;
  CheckFloorQuery(scene, "slab", panel.i, panel.j, panel.storey, f ? f->cells_x : 0,
                  f ? f->cells_y : 0);
  const FrameGeometry g = ComputeFrameGeometry(*scene.frame);
  const double x0 = g.x[panel.i], x1 = g.x[panel.i + 1];
  const double y0 = g.y[panel.j], y1 = g.y[panel.j + 1];
  std::vector<int> result;
  for (std::size_t e = 0; e < scene.elements.size(); ++e) {
    const ElementRecord& el = scene.elements[e];
    if (el.kind != MemberKind::kSlab || el.storey != panel.storey) continue;
    // A slab element lies inside one bay (its ends may be on the bay's beams): its midpoint.
    const Vec3 mid = 0.5 * (scene.nodes[el.n0].x + scene.nodes[el.n1].x);
    if (mid.x() > x0 && mid.x() < x1 && mid.y() > y0 && mid.y() < y1) {
      result.push_back(static_cast<int>(e));
    }
  }
  return result;
}

std::vector<int> ColumnNodes(const Scene& scene, int i, int j, int storey) {
  CheckColumnQuery(scene, i, j, storey);
  const FrameGeometry g = ComputeFrameGeometry(*scene.frame);
  const double tol = kLookupTolerance * Smallest(g.storey_height, {});
  const double z0 = g.z[storey - 1], z1 = g.z[storey];
  std::vector<std::pair<double, int>> found;
  for (std::size_t n = 0; n < scene.nodes.size(); ++n) {
    const NodeRecord& node = scene.nodes[n];
    if (node.kind != MemberKind::kColumn || !OnColumnLine(node.x, g, i, j)) continue;
    if (node.x.z() >= z0 - tol && node.x.z() <= z1 + tol) {
      found.emplace_back(node.x.z(), static_cast<int>(n));
    }
  }
  std::sort(found.begin(), found.end());
  std::vector<int> result;
  result.reserve(found.size());
  for (const auto& f : found) result.push_back(f.second);
  return result;
}

}  // namespace rubble
