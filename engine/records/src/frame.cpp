// The paper's regular frame: columns, principal beams and slab grids (docs/scene-format.md).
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
  g.h_c = p.alpha * p.lambda_c * p.H;
  g.b_c = p.delta_c * g.h_c;
  g.h_b = p.alpha * p.lambda_b * p.L;
  g.b_b = p.delta_b * g.h_b;
  g.h_s = p.alpha * p.lambda_s * p.L;
  g.n_column = MeshCount(p.n_column, p.H, g.h_c);
  g.n_beam = MeshCount(p.n_beam, p.L, g.h_b);
  g.L_c = p.H / g.n_column;
  g.L_s = p.L / g.n_beam;
  const std::int64_t nx = p.cells_x, ny = p.cells_y, nz = p.storeys;
  const std::int64_t nc = g.n_column, nb = g.n_beam;
  const std::int64_t columns = (nx + 1) * (ny + 1);
  const std::int64_t gx = SatAdd(SatMul(nx, nb), 1), gy = SatAdd(SatMul(ny, nb), 1);
  const std::int64_t floor_nodes = SatMul(gx, gy);
  g.node_count =
      SatAdd(SatAdd(columns, SatMul(SatMul(nz, columns), nc - 1)), SatMul(nz, floor_nodes));
  g.element_count = SatAdd(SatMul(SatMul(nz, columns), nc),
                           SatMul(nz, SatAdd(SatMul(gy, gx - 1), SatMul(gx, gy - 1))));
  return g;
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
  // Mesh size: guard the int32 indices and the memory before building anything.
  const FrameGeometry g = ComputeFrameGeometry(p);
  const double nodes_estimate =
      (p.cells_x + 1.0) * (p.cells_y + 1.0) * p.storeys * (static_cast<double>(g.n_column) + 1.0) +
      p.storeys * (p.cells_x * static_cast<double>(g.n_beam) + 1.0) *
          (p.cells_y * static_cast<double>(g.n_beam) + 1.0);
  if (nodes_estimate > static_cast<double>(kMaxFrameNodes)) {
    Fail(file, "frame", "alpha = " + FormatNumber(p.alpha) + ", cells = " + cells,
         "the frame would have about " + FormatNumber(std::round(nodes_estimate)) +
             " nodes, more than the limit " + std::to_string(kMaxFrameNodes) +
             " (raise alpha, or set n_column / n_beam)");
  }
}

void GenerateFrame(const FrameParams& p, Scene& scene) {
  ValidateFrameParams(p, scene.source_path);
  const FrameGeometry g = ComputeFrameGeometry(p);
  const int nx = p.cells_x, ny = p.cells_y, nz = p.storeys;
  const int nc = g.n_column, nb = g.n_beam;
  const int gx_count = nx * nb + 1, gy_count = ny * nb + 1;  // floor grid lines
  const int column_count = (nx + 1) * (ny + 1);

  scene.materials.assign(1, p.concrete);
  if (scene.materials[0].name.empty()) scene.materials[0].name = "concrete";
  const double density = p.concrete.density;
  scene.sections = {
      FrameSection("column", g.b_c, g.h_c, p.rho_c, kColumnTensionFraction),
      FrameSection("beam", g.b_b, g.h_b, p.rho_b, kBeamTensionFraction),
      FrameSection("slab", g.L_s, g.h_s, p.rho_s, kBeamTensionFraction),
  };
  constexpr int kColumnSection = 0, kBeamSection = 1, kSlabSection = 2;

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
  // Grid coordinate exact at the column lines: cell index times L plus the remainder.
  auto grid_coordinate = [&](int gi) { return (gi / nb) * p.L + (gi % nb) * g.L_s; };

  // Base nodes, clamped to the ground.
  std::vector<int> below(column_count);
  for (int j = 0; j <= ny; ++j) {
    for (int i = 0; i <= nx; ++i) {
      const int n = add_node(Vec3(i * p.L, j * p.L, 0.0), MemberKind::kColumn, 0, -1);
      scene.nodes[n].support = Support::kClamped;
      below[j * (nx + 1) + i] = n;
    }
  }

  std::vector<std::vector<int>> column_nodes(column_count);
  std::vector<int> floor(static_cast<std::size_t>(gx_count) * gy_count);
  const bool slab_elements_mass = p.slab_mass == SlabMass::kElements;
  const double portion_mass = slab_elements_mass ? 0.0 : density * g.L_s * g.L_s * g.h_s;
  const double cell_area = g.L_s * g.L_s;
  for (int s = 1; s <= nz; ++s) {
    const double z0 = (s - 1) * p.H;
    // Interior nodes of this storey's columns.
    for (int c = 0; c < column_count; ++c) {
      const Vec3 base = scene.nodes[below[c]].x;
      column_nodes[c].assign(1, below[c]);
      for (int k = 1; k < nc; ++k) {
        column_nodes[c].push_back(
            add_node(Vec3(base.x(), base.y(), z0 + k * g.L_c), MemberKind::kColumn, s, -1));
      }
    }
    // Floor grid at z = s H.
    for (int gy = 0; gy < gy_count; ++gy) {
      for (int gx = 0; gx < gx_count; ++gx) {
        const bool on_x_line = gy % nb == 0, on_y_line = gx % nb == 0;
        MemberKind kind = MemberKind::kSlab;
        int panel = -1;
        if (on_x_line && on_y_line) {
          kind = MemberKind::kColumn;
        } else if (on_x_line || on_y_line) {
          kind = MemberKind::kBeam;
        } else {
          panel = (s - 1) * nx * ny + (gy / nb) * nx + gx / nb;
        }
        floor[static_cast<std::size_t>(gy) * gx_count + gx] =
            add_node(Vec3(grid_coordinate(gx), grid_coordinate(gy), s * p.H), kind, s, panel);
      }
    }
    auto floor_node = [&](int gx, int gy) {
      return floor[static_cast<std::size_t>(gy) * gx_count + gx];
    };
    // Column elements, bottom to top, ending at the floor joint.
    for (int j = 0; j <= ny; ++j) {
      for (int i = 0; i <= nx; ++i) {
        const int c = j * (nx + 1) + i;
        column_nodes[c].push_back(floor_node(i * nb, j * nb));
        for (int k = 0; k < nc; ++k) {
          add_element(column_nodes[c][k], column_nodes[c][k + 1], kColumnSection,
                      MemberKind::kColumn, s, g.L_c, true);
        }
        below[c] = column_nodes[c].back();
      }
    }
    // X-direction elements: beams on the grid lines y = j L, slab elements between.
    for (int gy = 0; gy < gy_count; ++gy) {
      const bool beam = gy % nb == 0;
      for (int gx = 0; gx + 1 < gx_count; ++gx) {
        add_element(floor_node(gx, gy), floor_node(gx + 1, gy), beam ? kBeamSection : kSlabSection,
                    beam ? MemberKind::kBeam : MemberKind::kSlab, s, g.L_s,
                    beam || slab_elements_mass);
      }
    }
    // Y-direction elements.
    for (int gx = 0; gx < gx_count; ++gx) {
      const bool beam = gx % nb == 0;
      for (int gy = 0; gy + 1 < gy_count; ++gy) {
        add_element(floor_node(gx, gy), floor_node(gx, gy + 1), beam ? kBeamSection : kSlabSection,
                    beam ? MemberKind::kBeam : MemberKind::kSlab, s, g.L_s,
                    beam || slab_elements_mass);
      }
    }
    // Slab portions L_s x L_s x h_s and the floor's tributary areas: a quarter to each corner.
    for (int gy = 0; gy + 1 < gy_count; ++gy) {
      for (int gx = 0; gx + 1 < gx_count; ++gx) {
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

bool OnColumnLine(const Vec3& x, const FrameParams& p, int i, int j) {
  const double tol = kLookupTolerance * p.L;
  return std::abs(x.x() - i * p.L) <= tol && std::abs(x.y() - j * p.L) <= tol;
}

}  // namespace

std::vector<int> ColumnElements(const Scene& scene, int i, int j, int storey) {
  CheckColumnQuery(scene, i, j, storey);
  const FrameParams& p = *scene.frame;
  std::vector<std::pair<double, int>> found;
  for (std::size_t e = 0; e < scene.elements.size(); ++e) {
    const ElementRecord& el = scene.elements[e];
    if (el.kind != MemberKind::kColumn || el.storey != storey) continue;
    const Vec3& a = scene.nodes[el.n0].x;
    const Vec3& b = scene.nodes[el.n1].x;
    if (OnColumnLine(a, p, i, j) && OnColumnLine(b, p, i, j)) {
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
  const FrameParams& p = *scene.frame;
  const double tol = kLookupTolerance * p.L;
  const int a = along_x ? 0 : 1, b = along_x ? 1 : 0;  // along the span, across it
  const double start = (along_x ? beam.i : beam.j) * p.L, line = (along_x ? beam.j : beam.i) * p.L;
  const auto on_span = [&](const Vec3& x) {
    return std::abs(x[b] - line) <= tol && x[a] >= start - tol && x[a] <= start + p.L + tol;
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
  const FrameParams& p = *scene.frame;
  const double x0 = panel.i * p.L, y0 = panel.j * p.L;
  std::vector<int> result;
  for (std::size_t e = 0; e < scene.elements.size(); ++e) {
    const ElementRecord& el = scene.elements[e];
    if (el.kind != MemberKind::kSlab || el.storey != panel.storey) continue;
    // A slab element lies inside one bay (its ends may be on the bay's beams): its midpoint.
    const Vec3 mid = 0.5 * (scene.nodes[el.n0].x + scene.nodes[el.n1].x);
    if (mid.x() > x0 && mid.x() < x0 + p.L && mid.y() > y0 && mid.y() < y0 + p.L) {
      result.push_back(static_cast<int>(e));
    }
  }
  return result;
}

std::vector<int> ColumnNodes(const Scene& scene, int i, int j, int storey) {
  CheckColumnQuery(scene, i, j, storey);
  const FrameParams& p = *scene.frame;
  const double tol = kLookupTolerance * p.H;
  const double z0 = (storey - 1) * p.H, z1 = storey * p.H;
  std::vector<std::pair<double, int>> found;
  for (std::size_t n = 0; n < scene.nodes.size(); ++n) {
    const NodeRecord& node = scene.nodes[n];
    if (node.kind != MemberKind::kColumn || !OnColumnLine(node.x, p, i, j)) continue;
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
