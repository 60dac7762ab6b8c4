// Mechanism detectors: base-cutting, hammer, primary collapse, catastrophic wave, progressive
// punching and slab tilt in free fall (see mechanisms.hpp).
#include "rubble/analysis/mechanisms.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <set>
#include <tuple>

#include "rubble/engine/frame.hpp"
#include "rubble/engine/scene.hpp"

namespace rubble::analysis {
namespace {

constexpr int kColumn = static_cast<int>(MemberKind::kColumn);
constexpr int kBeam = static_cast<int>(MemberKind::kBeam);
constexpr int kSlab = static_cast<int>(MemberKind::kSlab);

Vec3 ClosestOnSegment(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double s = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return a + s * ab;
}

double DistanceToSegment(const Vec3& p, const Vec3& a, const Vec3& b) {
  return (p - ClosestOnSegment(p, a, b)).norm();
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Slack on grid coordinates, as a fraction of L (positions on the grid are exact to rounding).
constexpr double kGridTolerance = 1e-3;

// Neighbouring grid points of a joint: +x, -x, +y, -y.
constexpr int kArmDx[4] = {1, -1, 0, 0};
constexpr int kArmDy[4] = {0, 0, 1, -1};

bool FiniteIn(double x, double lo, double hi) { return std::isfinite(x) && x >= lo && x <= hi; }

// Ranks 1..n of x, ties given their average rank.
std::vector<double> Ranks(const std::vector<double>& x) {
  std::vector<std::size_t> order(x.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return x[a] < x[b]; });
  std::vector<double> rank(x.size());
  for (std::size_t k = 0; k < order.size();) {
    std::size_t end = k;
    while (end < order.size() && x[order[end]] == x[order[k]]) ++end;
    for (std::size_t q = k; q < end; ++q) rank[order[q]] = 0.5 * static_cast<double>(k + end + 1);
    k = end;
  }
  return rank;
}

// Spearman's rank correlation: Pearson's on the ranks. NaN when either has no spread.
double RankCorrelation(const std::vector<double>& x, const std::vector<double>& y) {
  const std::vector<double> rx = Ranks(x), ry = Ranks(y);
  const double n = static_cast<double>(x.size());
  double mx = 0, my = 0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    mx += rx[k] / n;
    my += ry[k] / n;
  }
  double sxy = 0, sxx = 0, syy = 0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    sxy += (rx[k] - mx) * (ry[k] - my);
    sxx += (rx[k] - mx) * (rx[k] - mx);
    syy += (ry[k] - my) * (ry[k] - my);
  }
  return sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : kNaN;
}

// Moves `next` past the failures of the time-sorted `list` at or before `time` (they had no
// earlier frame to be seen in); whether one falls in (time, next_time].
template <class List, class TimeOf>
bool FailureBetween(const List& list, std::size_t& next, double time, double next_time,
                    TimeOf time_of) {
  while (next < list.size() && time_of(list[next]) <= time) ++next;
  return next < list.size() && time_of(list[next]) <= next_time;
}

}  // namespace

const char* ToString(CollapsePoint p) {
  switch (p) {
    case CollapsePoint::kA:
      return "A";
    case CollapsePoint::kB:
      return "B";
    case CollapsePoint::kC:
      return "C";
    case CollapsePoint::kOther:
      break;
  }
  return "other";
}

bool MechanismOptions::IsValid(std::string* error) const {
  if (!(std::isfinite(contact_tolerance) && contact_tolerance >= 0)) {
    if (error)
      *error = "contact tolerance must be finite and >= 0, got " + FormatNumber(contact_tolerance);
    return false;
  }
  if (!(std::isfinite(hammer_window) && hammer_window >= 0)) {
    if (error)
      *error = "hammer window must be finite and >= 0 s, got " + FormatNumber(hammer_window);
    return false;
  }
  const auto fail = [&](const std::string& what, double value) {
    if (error) *error = what + ", got " + FormatNumber(value);
    return false;
  };
  if (hammer_wave_min_failures < 2) {
    return fail("hammer wave minimum failures must be >= 2", hammer_wave_min_failures);
  }
  if (!FiniteIn(hammer_wave_correlation, -1, 1)) {
    return fail("hammer wave correlation must be in [-1, 1]", hammer_wave_correlation);
  }
  if (!FiniteIn(hammer_wave_reach, 0, kInf)) {
    return fail("hammer wave reach must be finite and >= 0 (a fraction of L)", hammer_wave_reach);
  }
  if (!FiniteIn(primary_window, 0, kInf)) {
    return fail("primary window must be finite and >= 0 s", primary_window);
  }
  if (!(FiniteIn(point_radius, 0, 0.5) && point_radius > 0)) {
    return fail("point radius must be in (0, 0.5] (a fraction of L)", point_radius);
  }
  if (!FiniteIn(wave_window, 0, kInf)) {
    return fail("wave window must be finite and >= 0 s", wave_window);
  }
  if (!(FiniteIn(wave_panel_fraction, 0, 1) && wave_panel_fraction > 0)) {
    return fail("wave panel fraction must be in (0, 1]", wave_panel_fraction);
  }
  if (wave_min_panels < 1) return fail("wave minimum panels must be >= 1", wave_min_panels);
  if (wave_min_storeys < 1) return fail("wave minimum storeys must be >= 1", wave_min_storeys);
  if (!(FiniteIn(punch_radius, 0, 0.5) && punch_radius > 0)) {
    return fail("punch radius must be in (0, 0.5] (a fraction of L)", punch_radius);
  }
  if (!(FiniteIn(punch_joint_fraction, 0, 1) && punch_joint_fraction > 0)) {
    return fail("punch joint fraction must be in (0, 1]", punch_joint_fraction);
  }
  if (punch_min_storeys < 1) {
    return fail("punch minimum storeys must be >= 1", punch_min_storeys);
  }
  if (!(FiniteIn(tilt_max_drop, 0, kInf) && tilt_max_drop > 0)) {
    return fail("tilt maximum drop must be finite and > 0 (a fraction of H)", tilt_max_drop);
  }
  if (!FiniteIn(tilt_angle, 0, 90)) return fail("tilt angle must be in [0, 90] deg", tilt_angle);
  return true;
}

MechanismDetector::MechanismDetector(const RunStatic& run, const FailureData& failures,
                                     double drop_threshold, double ground_tolerance,
                                     const MechanismOptions& options)
    : run_(run),
      failures_(failures),
      drop_threshold_(drop_threshold),
      ground_tolerance_(ground_tolerance),
      options_(options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  const std::size_t n = run.NumNodes(), m = run.NumElements();
  report_.available = run.node_kind.size() == n && run.node_storey.size() == n &&
                      run.element_kind.size() == m && run.element_storey.size() == m &&
                      failures.failure_time.size() == m;
  if (!report_.available) return;
  for (double r : run.radius) max_radius_ = std::max(max_radius_, r);

  for (std::size_t e = 0; e < m; ++e) {
    if (run.element_kind[e] == kColumn && run.element_storey[e] == 1 &&
        std::isfinite(failures.failure_time[e]) && !failures.IsRemoved(e)) {
      ground_column_failures_.emplace_back(failures.failure_time[e], static_cast<int>(e));
    }
  }
  std::sort(ground_column_failures_.begin(), ground_column_failures_.end());
  report_.ground_column_failures = static_cast<int>(ground_column_failures_.size());

  // Static grids of the floors' beam and slab nodes, over their initial (x, y). A cell is as
  // wide as the search radius, so a query looks at the 3 x 3 cells around it.
  const double reach = 2 * max_radius_ * (1 + options.contact_tolerance) + drop_threshold;
  std::map<int, std::vector<std::int32_t>> floor_nodes;
  for (std::size_t i = 0; i < n; ++i) {
    const int kind = run.node_kind[i], floor = run.node_storey[i];
    if ((kind == kSlab || kind == kBeam) && floor >= 1) {
      floor_nodes[floor].push_back(static_cast<std::int32_t>(i));
    }
    if (kind == kSlab && floor >= 2) hammer_candidates_.push_back(static_cast<std::int32_t>(i));
  }
  for (auto& [floor, nodes] : floor_nodes) {
    FloorGrid g;
    double x1 = -kInf, y1 = -kInf;
    g.x0 = g.y0 = kInf;
    for (std::int32_t i : nodes) {
      const Vec3& p = run.initial_position[static_cast<std::size_t>(i)];
      g.x0 = std::min(g.x0, p.x());
      g.y0 = std::min(g.y0, p.y());
      x1 = std::max(x1, p.x());
      y1 = std::max(y1, p.y());
    }
    g.cell = std::max(reach, 1e-6);
    g.nx = static_cast<long>((x1 - g.x0) / g.cell) + 1;
    g.ny = static_cast<long>((y1 - g.y0) / g.cell) + 1;
    std::vector<std::size_t> cell_of(nodes.size());
    g.begin.assign(static_cast<std::size_t>(g.nx * g.ny) + 1, 0);
    for (std::size_t k = 0; k < nodes.size(); ++k) {
      const Vec3& p = run.initial_position[static_cast<std::size_t>(nodes[k])];
      const long cx = std::min(g.nx - 1, static_cast<long>((p.x() - g.x0) / g.cell));
      const long cy = std::min(g.ny - 1, static_cast<long>((p.y() - g.y0) / g.cell));
      cell_of[k] = static_cast<std::size_t>(cy * g.nx + cx);
      ++g.begin[cell_of[k] + 1];
    }
    for (std::size_t c = 1; c < g.begin.size(); ++c) g.begin[c] += g.begin[c - 1];
    g.nodes.resize(nodes.size());
    std::vector<std::size_t> fill(g.begin.begin(), g.begin.end() - 1);
    for (std::size_t k = 0; k < nodes.size(); ++k) g.nodes[fill[cell_of[k]]++] = nodes[k];
    floor_grid_.emplace(floor, std::move(g));
  }
  SetUpFrameGeometry();
}

void MechanismDetector::SetUpFrameGeometry() {
  const FrameParams& p = run_.frame;
  const std::size_t n = run_.NumNodes(), m = run_.NumElements();
  // The grid of L x L x H cells: a regular frame only (an irregular one has no mechanisms).
  geometry_ = run_.has_frame && IsRegularFrame(p) && std::isfinite(p.L) && p.L > 0 &&
              std::isfinite(p.H) && p.H > 0 && p.cells_x >= 1 && p.cells_y >= 1 &&
              run_.node_panel.size() == n;
  if (!geometry_) return;
  L_ = p.L;
  H_ = p.H;
  nx_ = p.cells_x;
  ny_ = p.cells_y;
  const double tol = kGridTolerance * L_;

  // Removed columns, by grid point and storey.
  std::set<std::tuple<int, int, int>> removed;
  for (std::size_t e = 0; e < m; ++e) {
    if (run_.element_kind[e] != kColumn || !failures_.IsRemoved(e)) continue;
    const Vec3 mid =
        0.5 * (run_.initial_position[static_cast<std::size_t>(run_.connectivity[2 * e])] +
               run_.initial_position[static_cast<std::size_t>(run_.connectivity[2 * e + 1])]);
    removed.emplace(static_cast<int>(std::lround(mid.x() / L_)),
                    static_cast<int>(std::lround(mid.y() / L_)), run_.element_storey[e]);
  }
  adjacent_cell_.assign(static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_), 0);
  for (const auto& [i, j, storey] : removed) {
    removed_.push_back({i, j, storey});
    for (int cy = j - 1; cy <= j; ++cy) {
      for (int cx = i - 1; cx <= i; ++cx) {
        if (cx >= 0 && cx < nx_ && cy >= 0 && cy < ny_) {
          adjacent_cell_[static_cast<std::size_t>(cy) * static_cast<std::size_t>(nx_) +
                         static_cast<std::size_t>(cx)] = 1;
        }
      }
    }
  }

  // Joints (column nodes at floor level), left out on the removed columns at and above them.
  const auto on_removed_line = [&](int i, int j, int floor) {
    for (const RemovedColumn& rc : removed_) {
      if (rc.i == i && rc.j == j && floor >= rc.storey) return true;
    }
    return false;
  };
  const int floors = p.storeys;
  std::vector<int> joint_at(static_cast<std::size_t>(floors + 1) *
                                static_cast<std::size_t>(ny_ + 1) *
                                static_cast<std::size_t>(nx_ + 1),
                            -1);
  const auto joint_slot = [&](int i, int j, int floor) -> int* {
    if (i < 0 || i > nx_ || j < 0 || j > ny_ || floor < 1 || floor > floors) return nullptr;
    return &joint_at[(static_cast<std::size_t>(floor) * static_cast<std::size_t>(ny_ + 1) +
                      static_cast<std::size_t>(j)) *
                         static_cast<std::size_t>(nx_ + 1) +
                     static_cast<std::size_t>(i)];
  };
  for (std::size_t a = 0; a < n; ++a) {
    const int floor = run_.node_storey[a];
    const Vec3& x = run_.initial_position[a];
    if (run_.node_kind[a] != kColumn || floor < 1 || !(std::abs(x.z() - floor * H_) <= tol)) {
      continue;
    }
    const int i = static_cast<int>(std::lround(x.x() / L_));
    const int j = static_cast<int>(std::lround(x.y() / L_));
    if (!(std::abs(x.x() - i * L_) <= tol && std::abs(x.y() - j * L_) <= tol)) continue;
    int* slot = joint_slot(i, j, floor);
    if (slot == nullptr || *slot >= 0 || on_removed_line(i, j, floor)) continue;
    *slot = static_cast<int>(joints_.size());
    joints_.push_back({static_cast<int>(a), floor, i, j, kInf, false});
  }
  // Arm cut times: the first counted failure of a floor beam element on the arm's line whose
  // nearer node is within punch_radius L of the joint.
  std::vector<std::array<double, 4>> arm_cut(joints_.size());
  for (auto& cuts : arm_cut) cuts.fill(kInf);
  const double reach = options_.punch_radius * L_;
  for (std::size_t e = 0; e < m; ++e) {
    if (run_.element_kind[e] != kBeam || !CountsAfterRemoval(e)) continue;
    const Vec3& a = run_.initial_position[static_cast<std::size_t>(run_.connectivity[2 * e])];
    const Vec3& b = run_.initial_position[static_cast<std::size_t>(run_.connectivity[2 * e + 1])];
    const Vec3 mid = 0.5 * (a + b);
    for (int axis = 0; axis < 2; ++axis) {  // 0: a line y = j L (along x); 1: x = i L
      const int across = 1 - axis;
      const int line = static_cast<int>(std::lround(mid[across] / L_));
      if (!(std::abs(a[across] - line * L_) <= tol && std::abs(b[across] - line * L_) <= tol)) {
        continue;
      }
      const int k = static_cast<int>(std::lround(mid[axis] / L_));  // nearest joint on the line
      const double side = mid[axis] - k * L_;
      const double near = std::min(std::abs(a[axis] - k * L_), std::abs(b[axis] - k * L_));
      if (!(near <= reach) || side == 0) continue;
      const int i = axis == 0 ? k : line, j = axis == 0 ? line : k;
      const int* slot = joint_slot(i, j, run_.element_storey[e]);
      if (slot == nullptr || *slot < 0) continue;
      const int arm = axis == 0 ? (side > 0 ? 0 : 1) : (side > 0 ? 2 : 3);
      double& cut = arm_cut[static_cast<std::size_t>(*slot)][static_cast<std::size_t>(arm)];
      cut = std::min(cut, failures_.failure_time[e]);
    }
  }
  for (std::size_t k = 0; k < joints_.size(); ++k) {
    Joint& joint = joints_[k];
    double last = -kInf;
    for (int arm = 0; arm < 4; ++arm) {
      const int i = joint.i + kArmDx[arm], j = joint.j + kArmDy[arm];
      if (i < 0 || i > nx_ || j < 0 || j > ny_) continue;  // no beam that way
      last = std::max(last, arm_cut[k][static_cast<std::size_t>(arm)]);
    }
    joint.punched = last > -kInf ? last : kInf;
    if (std::isfinite(joint.punched)) joint_order_.emplace_back(joint.punched, static_cast<int>(k));
  }
  std::sort(joint_order_.begin(), joint_order_.end());

  // Panels, for the tilt.
  for (std::size_t a = 0; a < n; ++a) {
    if (run_.node_kind[a] == kSlab && run_.node_panel[a] >= 0) {
      panels_[run_.node_panel[a]].nodes.push_back(static_cast<std::int32_t>(a));
    }
  }
  for (auto& [panel, track] : panels_) {
    Vec3 centre = Vec3::Zero();
    for (std::int32_t a : track.nodes) centre += run_.initial_position[static_cast<std::size_t>(a)];
    centre /= static_cast<double>(track.nodes.size());
    FallingPanel& f = track.seen;
    f.panel = panel;
    f.floor = run_.node_storey[static_cast<std::size_t>(track.nodes[0])];
    f.cell_x = std::clamp(static_cast<int>(std::floor(centre.x() / L_)), 0, nx_ - 1);
    f.cell_y = std::clamp(static_cast<int>(std::floor(centre.y() / L_)), 0, ny_ - 1);
  }

  // Drag: beam failures and the panels beside each beam.
  std::map<std::tuple<int, int, int>, int> panel_at;  // (floor, cell x, cell y) -> panel
  for (const auto& [panel, track] : panels_) {
    panel_at[{track.seen.floor, track.seen.cell_x, track.seen.cell_y}] = panel;
  }
  for (std::size_t e = 0; e < m; ++e) {
    if (run_.element_kind[e] != kBeam || !std::isfinite(failures_.failure_time[e]) ||
        failures_.IsRemoved(e)) {
      continue;
    }
    const PlacedFailure f = Failure(e);
    const Vec3& a = run_.initial_position[static_cast<std::size_t>(run_.connectivity[2 * e])];
    const Vec3& b = run_.initial_position[static_cast<std::size_t>(run_.connectivity[2 * e + 1])];
    BeamFailure bf;
    bf.time = f.time;
    bf.element = static_cast<int>(e);
    const bool along_x = std::abs(a.y() - b.y()) <= tol;
    const int cx = static_cast<int>(std::floor(f.position.x() / L_));
    const int cy = static_cast<int>(std::floor(f.position.y() / L_));
    const int line =
        static_cast<int>(std::lround((along_x ? f.position.y() : f.position.x()) / L_));
    for (int side = 0; side < 2; ++side) {
      const int x = along_x ? cx : line - 1 + side, y = along_x ? line - 1 + side : cy;
      const auto it = panel_at.find({f.storey, x, y});
      if (it != panel_at.end()) bf.panel[side] = it->second;
    }
    beam_failures_.push_back(bf);
  }
  std::sort(beam_failures_.begin(), beam_failures_.end(),
            [](const BeamFailure& u, const BeamFailure& v) {
              return std::pair{u.time, u.element} < std::pair{v.time, v.element};
            });
}

void MechanismDetector::DetectDrag(double time, double next_time, const Components& components,
                                   const std::vector<Vec3>& position) {
  if (!FailureBetween(beam_failures_, next_beam_failure_, time, next_time,
                      [](const BeamFailure& f) { return f.time; })) {
    return;
  }
  // Falling spheres (non-standing, dropped), binned on a 3-D grid of cells as wide as the
  // largest contact reach; sizes of the components.
  const std::size_t n = run_.NumNodes();
  const double cell = std::max(2 * max_radius_ * (1 + options_.contact_tolerance), 1e-6);
  const auto key = [&](const Vec3& x) {
    const auto c = [&](double v) {
      return static_cast<std::int64_t>(std::floor(v / cell)) & 0x1FFFFF;
    };
    return (c(x.x()) << 42) | (c(x.y()) << 21) | c(x.z());
  };
  std::vector<int> size(static_cast<std::size_t>(components.count), 0);
  std::vector<std::pair<std::int64_t, std::int32_t>> binned;
  for (std::size_t j = 0; j < n; ++j) {
    const auto c = static_cast<std::size_t>(components.label[j]);
    ++size[c];
    if (standing_scratch_[c] || !position[j].allFinite() ||
        !(run_.initial_position[j].z() - position[j].z() > drop_threshold_)) {
      continue;
    }
    binned.emplace_back(key(position[j]), static_cast<std::int32_t>(j));
  }
  std::sort(binned.begin(), binned.end());
  std::map<int, bool> standing_panel;  // computed on demand for this frame
  const auto is_standing = [&](int panel) {
    if (panel < 0) return false;
    const auto it = standing_panel.find(panel);
    if (it != standing_panel.end()) return it->second;
    const std::vector<std::int32_t>& nodes = panels_.at(panel).nodes;
    std::size_t in_place = 0;
    for (std::int32_t ai : nodes) {
      const auto a = static_cast<std::size_t>(ai);
      if (standing_scratch_[static_cast<std::size_t>(components.label[a])] &&
          run_.initial_position[a].z() - position[a].z() <= drop_threshold_) {
        ++in_place;
      }
    }
    return standing_panel[panel] = 2 * in_place > nodes.size();
  };
  for (; next_beam_failure_ < beam_failures_.size() &&
         beam_failures_[next_beam_failure_].time <= next_time;
       ++next_beam_failure_) {
    const BeamFailure& bf = beam_failures_[next_beam_failure_];
    const auto e = static_cast<std::size_t>(bf.element);
    const auto a = static_cast<std::size_t>(run_.connectivity[2 * e]);
    const auto b = static_cast<std::size_t>(run_.connectivity[2 * e + 1]);
    if (!standing_scratch_[static_cast<std::size_t>(components.label[a])]) continue;
    const int panel = is_standing(bf.panel[0])   ? bf.panel[0]
                      : is_standing(bf.panel[1]) ? bf.panel[1]
                                                 : -1;
    if (panel < 0) continue;
    ++report_.standing_perimeter_failures;
    if (!(position[a].allFinite() && position[b].allFinite())) continue;
    const double r_beam = std::max(run_.radius[a], run_.radius[b]);
    const double reach_max = (max_radius_ + r_beam) * (1 + options_.contact_tolerance);
    const Vec3 lo = position[a].cwiseMin(position[b]) - Vec3::Constant(reach_max);
    const Vec3 hi = position[a].cwiseMax(position[b]) + Vec3::Constant(reach_max);
    DragEvent best;
    const auto lo_c = [&](double v) { return static_cast<std::int64_t>(std::floor(v / cell)); };
    for (std::int64_t ix = lo_c(lo.x()); ix <= lo_c(hi.x()); ++ix) {
      for (std::int64_t iy = lo_c(lo.y()); iy <= lo_c(hi.y()); ++iy) {
        for (std::int64_t iz = lo_c(lo.z()); iz <= lo_c(hi.z()); ++iz) {
          const std::int64_t k =
              ((ix & 0x1FFFFF) << 42) | ((iy & 0x1FFFFF) << 21) | (iz & 0x1FFFFF);
          auto it = std::lower_bound(binned.begin(), binned.end(), std::pair{k, std::int32_t{-1}});
          for (; it != binned.end() && it->first == k; ++it) {
            const auto j = static_cast<std::size_t>(it->second);
            const double reach = (run_.radius[j] + r_beam) * (1 + options_.contact_tolerance);
            const Vec3 normal =
                position[j] - ClosestOnSegment(position[j], position[a], position[b]);
            if (!(normal.norm() <= reach)) continue;
            // From above or below: not lateral.
            if (!(std::abs(normal.z()) <= std::hypot(normal.x(), normal.y()))) continue;
            if (best.debris_node < 0 ||
                position[j].z() < position[static_cast<std::size_t>(best.debris_node)].z()) {
              best.debris_node = static_cast<int>(j);
              best.debris_fragment_nodes = size[static_cast<std::size_t>(components.label[j])];
            }
          }
        }
      }
    }
    if (best.debris_node < 0) continue;
    best.element = bf.element;
    best.floor = run_.element_storey[e];
    best.time = bf.time;
    best.frame_time = time;
    best.panel = panel;
    report_.drag.push_back(best);
    dragged_panels_.insert(panel);
  }
  report_.dragged_panels = static_cast<int>(dragged_panels_.size());
}

bool MechanismDetector::CountsAfterRemoval(std::size_t e) const {
  const double t = failures_.failure_time[e];
  return std::isfinite(t) && !failures_.IsRemoved(e) &&
         (!failures_.removal_time || t >= *failures_.removal_time);
}

bool MechanismDetector::InFootprint(double x, double y, double tol) const {
  for (int cy = 0; cy < ny_; ++cy) {
    for (int cx = 0; cx < nx_; ++cx) {
      if (!adjacent_cell_[static_cast<std::size_t>(cy) * static_cast<std::size_t>(nx_) +
                          static_cast<std::size_t>(cx)]) {
        continue;
      }
      if (x >= cx * L_ - tol && x <= (cx + 1) * L_ + tol && y >= cy * L_ - tol &&
          y <= (cy + 1) * L_ + tol) {
        return true;
      }
    }
  }
  return false;
}

PlacedFailure MechanismDetector::Failure(std::size_t e) const {
  PlacedFailure f;
  f.element = static_cast<int>(e);
  f.kind = run_.element_kind[e];
  f.storey = run_.element_storey[e];
  f.time = failures_.failure_time[e];
  f.position =
      0.5 * (run_.initial_position[static_cast<std::size_t>(run_.connectivity[2 * e])] +
             run_.initial_position[static_cast<std::size_t>(run_.connectivity[2 * e + 1])]);
  return f;
}

FirstFailure MechanismDetector::Place(std::size_t e) const {
  FirstFailure out;
  out.failure = Failure(e);
  out.point_distance = kNaN;
  const Vec3& m = out.failure.position;
  const int kind = out.failure.kind, floor = out.failure.storey;
  if ((kind != kBeam && kind != kSlab) || !InFootprint(m.x(), m.y(), kGridTolerance * L_)) {
    return out;
  }
  // Tributary count of the span from grid point (i, j) towards arm `arm`: existing cells on
  // its two sides.
  const auto tributary = [&](int i, int j, int arm) {
    int count = 0;
    for (int side = -1; side <= 0; ++side) {
      const int cx = kArmDx[arm] != 0 ? std::min(i, i + kArmDx[arm]) : i + side;
      const int cy = kArmDy[arm] != 0 ? std::min(j, j + kArmDy[arm]) : j + side;
      if (cx >= 0 && cx < nx_ && cy >= 0 && cy < ny_) ++count;
    }
    return count;
  };
  double best = kInf;
  for (const RemovedColumn& rc : removed_) {
    if (floor < rc.storey) continue;
    int most = 0;
    for (int arm = 0; arm < 4; ++arm) {
      const int i = rc.i + kArmDx[arm], j = rc.j + kArmDy[arm];
      if (i >= 0 && i <= nx_ && j >= 0 && j <= ny_)
        most = std::max(most, tributary(rc.i, rc.j, arm));
    }
    // B, with the span whose line is nearest the midpoint.
    const double bx = rc.i * L_, by = rc.j * L_;
    const double to_b = std::hypot(m.x() - bx, m.y() - by);
    if (to_b < best) {
      best = to_b;
      out.point = CollapsePoint::kB;
      double nearest_line = kInf;
      for (int arm = 0; arm < 4; ++arm) {
        const int i = rc.i + kArmDx[arm], j = rc.j + kArmDy[arm];
        if (i < 0 || i > nx_ || j < 0 || j > ny_) continue;
        const double along = (m.x() - bx) * kArmDx[arm] + (m.y() - by) * kArmDy[arm];
        const double off = std::abs((m.x() - bx) * kArmDy[arm] - (m.y() - by) * kArmDx[arm]);
        if (along >= 0 && off < nearest_line) {
          nearest_line = off;
          out.facade_span = tributary(rc.i, rc.j, arm) == 1;
        }
      }
    }
    for (int arm = 0; arm < 4; ++arm) {
      const int i = rc.i + kArmDx[arm], j = rc.j + kArmDy[arm];
      if (i < 0 || i > nx_ || j < 0 || j > ny_) continue;
      const double d = std::hypot(m.x() - i * L_, m.y() - j * L_);
      if (d < best) {
        best = d;
        const int count = tributary(rc.i, rc.j, arm);
        out.point = count == most ? CollapsePoint::kA : CollapsePoint::kC;
        out.facade_span = count == 1;
      }
    }
  }
  if (best <= options_.point_radius * L_) {
    out.point_distance = best;
  } else {
    out.point = CollapsePoint::kOther;
    out.facade_span = false;
  }
  return out;
}

void MechanismDetector::Observe(double time, double next_time, const Components& components,
                                const std::vector<Vec3>& position) {
  ++report_.frames;
  if (!report_.available) return;
  if (position.size() != run_.NumNodes() || components.label.size() != run_.NumNodes()) {
    throw InputError("mechanism detector: frame does not have " + std::to_string(run_.NumNodes()) +
                     " nodes");
  }
  standing_scratch_.assign(static_cast<std::size_t>(components.count), 0);
  for (int c : components.standing) standing_scratch_[static_cast<std::size_t>(c)] = 1;
  DetectBaseCutting(time, next_time, components, position);
  DetectHammer(time, components, position);
  if (geometry_) {
    CheckJointsInPlace(time, next_time, components, position);
    DetectDrag(time, next_time, components, position);
    DetectTilt(time, components, position);
  }
}

void MechanismDetector::DetectTilt(double time, const Components& components,
                                   const std::vector<Vec3>& position) {
  for (auto& [panel, track] : panels_) {
    // The body: the most common non-standing component among the panel's nodes.
    label_scratch_.clear();
    for (std::int32_t a : track.nodes) {
      const int c = components.label[static_cast<std::size_t>(a)];
      if (!standing_scratch_[static_cast<std::size_t>(c)]) label_scratch_.push_back(c);
    }
    if (2 * label_scratch_.size() <= track.nodes.size()) continue;
    std::sort(label_scratch_.begin(), label_scratch_.end());
    int body = -1;
    std::size_t most = 0;
    for (std::size_t k = 0; k < label_scratch_.size();) {
      std::size_t end = k;
      while (end < label_scratch_.size() && label_scratch_[end] == label_scratch_[k]) ++end;
      if (end - k > most) {
        most = end - k;
        body = label_scratch_[k];
      }
      k = end;
    }
    if (2 * most <= track.nodes.size()) continue;
    Vec3 mean = Vec3::Zero();
    double drop = 0;
    bool finite = true;
    for (std::int32_t ai : track.nodes) {
      const auto a = static_cast<std::size_t>(ai);
      if (components.label[a] != body) continue;
      finite = finite && position[a].allFinite();
      mean += position[a];
      drop += run_.initial_position[a].z() - position[a].z();
    }
    if (!finite) continue;
    mean /= static_cast<double>(most);
    drop /= static_cast<double>(most);
    if (!(drop > drop_threshold_ && drop <= options_.tilt_max_drop * H_)) continue;
    Mat3 covariance = Mat3::Zero();
    for (std::int32_t ai : track.nodes) {
      const auto a = static_cast<std::size_t>(ai);
      if (components.label[a] != body) continue;
      const Vec3 d = position[a] - mean;
      covariance += d * d.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Mat3> eigen(covariance);
    const Vec3 values = eigen.eigenvalues();                           // ascending
    if (!(values(1) > 1e-12 * std::max(values(2), 1e-300))) continue;  // collinear: no plane
    const double tilt = std::acos(std::min(1.0, std::abs(eigen.eigenvectors().col(0).z()))) * 180 /
                        std::numbers::pi;
    FallingPanel& f = track.seen;
    if (f.frames == 0) f.first_time = time;
    ++f.frames;
    if (f.frames == 1 || tilt > f.tilt_deg) {
      f.tilt_deg = tilt;
      f.time = time;
      f.drop = drop;
    }
  }
}

void MechanismDetector::CheckJointsInPlace(double time, double next_time,
                                           const Components& components,
                                           const std::vector<Vec3>& position) {
  // As for base-cutting: a joint punched at or before this frame had no earlier frame.
  for (; next_joint_ < joint_order_.size() && joint_order_[next_joint_].first <= next_time;
       ++next_joint_) {
    if (joint_order_[next_joint_].first <= time) continue;
    Joint& joint = joints_[static_cast<std::size_t>(joint_order_[next_joint_].second)];
    const auto a = static_cast<std::size_t>(joint.node);
    joint.in_place = standing_scratch_[static_cast<std::size_t>(components.label[a])] &&
                     run_.initial_position[a].z() - position[a].z() <= drop_threshold_;
  }
}

void MechanismDetector::DetectBaseCutting(double time, double next_time,
                                          const Components& components,
                                          const std::vector<Vec3>& position) {
  if (!FailureBetween(ground_column_failures_, next_ground_failure_, time, next_time,
                      [](const std::pair<double, int>& f) { return f.first; })) {
    return;
  }
  // Per component: touches the ground, and its size.
  const std::size_t n = run_.NumNodes();
  std::vector<char> grounded(static_cast<std::size_t>(components.count), 0);
  std::vector<int> size(static_cast<std::size_t>(components.count), 0);
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<std::size_t>(components.label[i]);
    ++size[c];
    if (position[i].z() - run_.radius[i] <= ground_tolerance_ * run_.radius[i]) grounded[c] = 1;
  }
  const double key_scale = run_.has_frame && run_.frame.L > 0 ? run_.frame.L : 1e-3;
  for (; next_ground_failure_ < ground_column_failures_.size() &&
         ground_column_failures_[next_ground_failure_].first <= next_time;
       ++next_ground_failure_) {
    const auto [t_fail, e] = ground_column_failures_[next_ground_failure_];
    const auto a = static_cast<std::size_t>(run_.connectivity[2 * static_cast<std::size_t>(e)]);
    const auto b = static_cast<std::size_t>(run_.connectivity[2 * static_cast<std::size_t>(e) + 1]);
    const double r_col = std::max(run_.radius[a], run_.radius[b]);
    const int own_a = components.label[a], own_b = components.label[b];
    BaseCuttingEvent best;
    for (std::size_t j = 0; j < n; ++j) {
      const int c = components.label[j];
      const auto cu = static_cast<std::size_t>(c);
      if (c == own_a || c == own_b || standing_scratch_[cu] || !grounded[cu]) continue;
      const double reach = (run_.radius[j] + r_col) * (1 + options_.contact_tolerance);
      // Written so that a non-finite position never counts as a contact.
      if (!(DistanceToSegment(position[j], position[a], position[b]) <= reach)) continue;
      if (best.rubble_node < 0 || position[j].z() < best.contact_height) {
        best.rubble_node = static_cast<int>(j);
        best.contact_height = position[j].z();
        best.rubble_fragment_nodes = size[cu];
      }
    }
    if (best.rubble_node < 0) continue;
    best.element = e;
    best.time = t_fail;
    best.frame_time = time;
    report_.base_cutting.push_back(best);
    const Vec3& p0 = run_.initial_position[a];
    ++cut_columns_[{std::lround(p0.x() / key_scale), std::lround(p0.y() / key_scale)}];
  }
  report_.base_cut_columns = static_cast<int>(cut_columns_.size());
}

void MechanismDetector::DetectHammer(double time, const Components& components,
                                     const std::vector<Vec3>& position) {
  for (std::int32_t ii : hammer_candidates_) {
    const auto i = static_cast<std::size_t>(ii);
    if (!(run_.initial_position[i].z() - position[i].z() > drop_threshold_)) continue;
    const int floor = run_.node_storey[i];
    const std::pair<int, int> key{floor, floor - 1};
    // After the first contact of a floor pair its contacts are collected for hammer_window.
    auto event = hammer_events_.find(key);
    if (event != hammer_events_.end() && time > event->second.time + options_.hammer_window) {
      continue;
    }
    const auto grid_it = floor_grid_.find(floor - 1);
    if (grid_it == floor_grid_.end()) continue;
    const FloorGrid& g = grid_it->second;
    // Cells outside the grid (or a non-finite position) have no neighbours to look at.
    const double fx = std::floor((position[i].x() - g.x0) / g.cell);
    const double fy = std::floor((position[i].y() - g.y0) / g.cell);
    if (!(fx >= -1 && fx <= static_cast<double>(g.nx) && fy >= -1 &&
          fy <= static_cast<double>(g.ny))) {
      continue;
    }
    const auto cx = static_cast<long>(fx), cy = static_cast<long>(fy);
    for (long y = std::max(0L, cy - 1); y <= std::min(g.ny - 1, cy + 1); ++y) {
      for (long x = std::max(0L, cx - 1); x <= std::min(g.nx - 1, cx + 1); ++x) {
        const auto cell = static_cast<std::size_t>(y * g.nx + x);
        for (std::size_t k = g.begin[cell]; k < g.begin[cell + 1]; ++k) {
          const auto j = static_cast<std::size_t>(g.nodes[k]);
          if (!standing_scratch_[static_cast<std::size_t>(components.label[j])]) continue;
          if (run_.initial_position[j].z() - position[j].z() > drop_threshold_) continue;
          const double reach = (run_.radius[i] + run_.radius[j]) * (1 + options_.contact_tolerance);
          if (!((position[i] - position[j]).squaredNorm() <= reach * reach)) continue;
          if (event == hammer_events_.end()) {
            HammerEvent ev;
            ev.floor_from = floor;
            ev.floor_hit = floor - 1;
            ev.time = time;
            ev.falling_node = static_cast<int>(i);
            ev.hit_node = static_cast<int>(j);
            event = hammer_events_.emplace(key, ev).first;
          }
          hammer_hits_[key].insert(static_cast<std::int32_t>(j));
        }
      }
    }
  }
}

MechanismReport MechanismDetector::Finish() const {
  MechanismReport r = report_;
  for (const auto& [key, ev] : hammer_events_) {
    HammerEvent out = ev;
    std::vector<double> times, distances;
    const std::set<std::int32_t>& hits = hammer_hits_.at(key);
    out.hit_nodes = static_cast<int>(hits.size());
    for (std::size_t e = 0; e < run_.NumElements() && report_.available; ++e) {
      const int kind = run_.element_kind[e];
      if ((kind != kBeam && kind != kSlab) || run_.element_storey[e] != ev.floor_hit) continue;
      const double t = failures_.failure_time[e];
      if (t >= ev.time && t <= ev.time + options_.hammer_window && !failures_.IsRemoved(e)) {
        ++out.floor_failures_after;
        const Vec3 mid = Failure(e).position;
        times.push_back(t);
        double d = kInf;
        for (std::int32_t j : hits) {
          const Vec3& hit = run_.initial_position[static_cast<std::size_t>(j)];
          d = std::min(d, std::hypot(mid.x() - hit.x(), mid.y() - hit.y()));
        }
        distances.push_back(d);
      }
    }
    out.wave_correlation = times.size() >= 2 ? RankCorrelation(times, distances) : kNaN;
    out.wave_reach_time = kNaN;
    for (std::size_t k = 0; k < times.size(); ++k) {
      if (k == 0 || distances[k] > out.wave_reach) {
        out.wave_reach = distances[k];
        out.wave_reach_time = times[k];
      }
    }
    out.wave = geometry_ && static_cast<int>(times.size()) >= options_.hammer_wave_min_failures &&
               out.wave_correlation >= options_.hammer_wave_correlation &&
               out.wave_reach >= options_.hammer_wave_reach * L_;
    r.hammer.push_back(out);
  }
  std::sort(r.hammer.begin(), r.hammer.end(),
            [](const HammerEvent& a, const HammerEvent& b) { return a.time < b.time; });
  if (report_.available && geometry_) {
    FindPrimary(r);
    FindWave(r);
    FindPunching(r);
  }
  r.median_tilt_deg = kNaN;
  std::vector<double> tilts;
  for (const auto& [panel, track] : panels_) {
    if (track.seen.frames == 0) continue;
    FallingPanel f = track.seen;
    f.tilted = f.tilt_deg > options_.tilt_angle;
    r.tilted_panels += f.tilted ? 1 : 0;
    tilts.push_back(f.tilt_deg);
    r.falling_panels.push_back(f);
  }
  std::sort(r.falling_panels.begin(), r.falling_panels.end(),
            [](const FallingPanel& a, const FallingPanel& b) {
              return std::pair{a.floor, a.panel} < std::pair{b.floor, b.panel};
            });
  if (!tilts.empty()) {
    std::sort(tilts.begin(), tilts.end());
    const std::size_t h = tilts.size() / 2;
    r.median_tilt_deg = tilts.size() % 2 ? tilts[h] : 0.5 * (tilts[h - 1] + tilts[h]);
  }
  return r;
}

void MechanismDetector::FindPrimary(MechanismReport& r) const {
  PrimaryCollapse& p = r.primary;
  p.available = !removed_.empty();
  p.removed = removed_;
  p.time = kNaN;
  if (!p.available) return;
  const std::size_t m = run_.NumElements();
  double t1 = kInf;
  for (std::size_t e = 0; e < m; ++e) {
    if (CountsAfterRemoval(e)) t1 = std::min(t1, failures_.failure_time[e]);
  }
  if (!std::isfinite(t1)) return;
  p.started = true;
  p.time = t1;
  bool seen[4] = {false, false, false, false};
  const double tol = kGridTolerance * L_;
  for (std::size_t e = 0; e < m; ++e) {
    if (!CountsAfterRemoval(e)) continue;
    const double t = failures_.failure_time[e];
    if (t == t1) {
      p.first.push_back(Place(e));
      seen[static_cast<int>(p.first.back().point)] = true;
    }
    if (t > t1 + options_.primary_window) continue;
    ++p.window_failures;
    const Vec3& a = run_.initial_position[static_cast<std::size_t>(run_.connectivity[2 * e])];
    const Vec3& b = run_.initial_position[static_cast<std::size_t>(run_.connectivity[2 * e + 1])];
    if (InFootprint(a.x(), a.y(), tol) || InFootprint(b.x(), b.y(), tol)) continue;
    ++p.outside_failures;
    if (!p.first_outside || t < p.first_outside->time) p.first_outside = Failure(e);
  }
  for (CollapsePoint point :
       {CollapsePoint::kA, CollapsePoint::kB, CollapsePoint::kC, CollapsePoint::kOther}) {
    if (!seen[static_cast<int>(point)]) continue;
    if (!p.point.empty()) p.point += "+";
    p.point += ToString(point);
  }
  p.local = p.outside_failures == 0;
}

void MechanismDetector::FindWave(MechanismReport& r) const {
  struct PanelInfo {
    int floor = 0, cell_x = 0, cell_y = 0, elements = 0;
  };
  std::map<int, PanelInfo> panels;             // distant panels
  std::vector<std::pair<double, int>> events;  // (failure time, panel), distant panels only
  const std::size_t m = run_.NumElements();
  for (std::size_t e = 0; e < m; ++e) {
    if (run_.element_kind[e] != kSlab) continue;
    const auto a = static_cast<std::size_t>(run_.connectivity[2 * e]);
    const auto b = static_cast<std::size_t>(run_.connectivity[2 * e + 1]);
    const auto on_line = [&](std::size_t i) {
      return run_.node_kind[i] == kBeam || run_.node_kind[i] == kColumn;
    };
    const auto interior = [&](std::size_t i) {
      return run_.node_kind[i] == kSlab && run_.node_panel[i] >= 0;
    };
    std::size_t slab_node;
    if (interior(a) && on_line(b)) {
      slab_node = a;
    } else if (interior(b) && on_line(a)) {
      slab_node = b;
    } else {
      continue;
    }
    const Vec3& x = run_.initial_position[slab_node];
    const int cx = std::clamp(static_cast<int>(std::floor(x.x() / L_)), 0, nx_ - 1);
    const int cy = std::clamp(static_cast<int>(std::floor(x.y() / L_)), 0, ny_ - 1);
    if (adjacent_cell_[static_cast<std::size_t>(cy) * static_cast<std::size_t>(nx_) +
                       static_cast<std::size_t>(cx)]) {
      continue;
    }
    const int panel = run_.node_panel[slab_node];
    PanelInfo& info = panels[panel];
    if (info.elements == 0) info = {run_.node_storey[slab_node], cx, cy, 0};
    ++info.elements;
    if (CountsAfterRemoval(e)) events.emplace_back(failures_.failure_time[e], panel);
  }
  r.distant_separation_failures = static_cast<int>(events.size());
  std::sort(events.begin(), events.end());

  // Sliding window [t_i, t_i + wave_window] over the events.
  std::map<int, int> in_window;     // panel -> its failures in the window
  std::map<int, int> separated_on;  // floor -> separated panels in the window
  int separated = 0;
  const auto is_separated = [&](int panel, int count) {
    return count >= options_.wave_panel_fraction * panels.at(panel).elements - 1e-9;
  };
  const auto change = [&](int panel, int delta) {
    int& count = in_window[panel];
    const bool before = count > 0 && is_separated(panel, count);
    count += delta;
    const bool after = count > 0 && is_separated(panel, count);
    if (before == after) return;
    const int floor = panels.at(panel).floor;
    separated += after ? 1 : -1;
    int& on_floor = separated_on[floor];
    on_floor += after ? 1 : -1;
    if (on_floor == 0) separated_on.erase(floor);
  };
  std::size_t j = 0;
  for (std::size_t i = 0; i < events.size(); ++i) {
    while (j < events.size() && events[j].first <= events[i].first + options_.wave_window) {
      change(events[j].second, +1);
      ++j;
    }
    if (separated >= options_.wave_min_panels &&
        static_cast<int>(separated_on.size()) >= options_.wave_min_storeys) {
      CatastrophicWave wave;
      wave.start = kInf;
      wave.end = -kInf;
      std::map<int, WavePanel> found;
      for (std::size_t k = i; k < j; ++k) {
        const auto [t, panel] = events[k];
        if (!is_separated(panel, in_window[panel])) continue;
        const PanelInfo& info = panels.at(panel);
        WavePanel& w = found[panel];
        if (w.failures == 0) {
          w = {panel, info.floor, info.cell_x, info.cell_y, 0, info.elements, t};
        }
        ++w.failures;
        ++wave.failures;
        wave.start = std::min(wave.start, t);
        wave.end = std::max(wave.end, t);
      }
      std::set<int> floors;
      for (const auto& [panel, w] : found) {
        wave.panels.push_back(w);
        floors.insert(w.floor);
      }
      std::sort(wave.panels.begin(), wave.panels.end(), [](const WavePanel& a, const WavePanel& b) {
        return std::pair{a.floor, a.panel} < std::pair{b.floor, b.panel};
      });
      wave.floors.assign(floors.begin(), floors.end());
      r.wave = std::move(wave);
      return;
    }
    change(events[i].second, -1);
  }
}

void MechanismDetector::FindPunching(MechanismReport& r) const {
  std::map<int, std::vector<double>> punched;  // floor -> t_J of the joints punched in place
  std::map<int, int> joints;                   // floor -> joints
  for (const Joint& joint : joints_) {
    ++joints[joint.floor];
    if (joint.in_place && std::isfinite(joint.punched))
      punched[joint.floor].push_back(joint.punched);
  }
  for (auto& [floor, times] : punched) {
    const int total = joints.at(floor);
    const auto need = static_cast<std::size_t>(
        std::max(1.0, std::ceil(options_.punch_joint_fraction * total - 1e-9)));
    if (times.size() < need) continue;
    std::sort(times.begin(), times.end());
    r.punched_floors.push_back({floor, times[need - 1], static_cast<int>(times.size()), total});
  }
  // Time order; floors punched in the same step, the upper first.
  std::sort(r.punched_floors.begin(), r.punched_floors.end(),
            [](const PunchedFloor& a, const PunchedFloor& b) {
              return a.time != b.time ? a.time < b.time : a.floor > b.floor;
            });
  const std::size_t n = r.punched_floors.size();
  r.progressive_punching = static_cast<int>(n) >= options_.punch_min_storeys;
  if (n < 2) return;
  bool down = true, up = true, same = true;
  for (std::size_t k = 1; k < n; ++k) {
    const PunchedFloor &prev = r.punched_floors[k - 1], &next = r.punched_floors[k];
    const bool later = next.time > prev.time;
    same = same && !later;
    down = down && later && next.floor < prev.floor;
    up = up && later && next.floor > prev.floor;
  }
  r.punching_direction = down ? "downward" : up ? "upward" : same ? "simultaneous" : "mixed";
}

}  // namespace rubble::analysis
