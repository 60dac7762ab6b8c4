// Base-cutting and hammer detectors (see mechanisms.hpp).
#include "rubble/analysis/mechanisms.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "rubble/engine/scene.hpp"

namespace rubble::analysis {
namespace {

constexpr int kColumn = static_cast<int>(MemberKind::kColumn);
constexpr int kBeam = static_cast<int>(MemberKind::kBeam);
constexpr int kSlab = static_cast<int>(MemberKind::kSlab);

double DistanceToSegment(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double s = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (p - (a + s * ab)).norm();
}

}  // namespace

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
}

void MechanismDetector::DetectBaseCutting(double time, double next_time,
                                          const Components& components,
                                          const std::vector<Vec3>& position) {
  // Failures at or before this frame had no earlier frame to be seen in.
  while (next_ground_failure_ < ground_column_failures_.size() &&
         ground_column_failures_[next_ground_failure_].first <= time) {
    ++next_ground_failure_;
  }
  if (next_ground_failure_ >= ground_column_failures_.size() ||
      ground_column_failures_[next_ground_failure_].first > next_time) {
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
    if (hammer_events_.count(key)) continue;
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
    bool found = false;
    for (long y = std::max(0L, cy - 1); y <= std::min(g.ny - 1, cy + 1) && !found; ++y) {
      for (long x = std::max(0L, cx - 1); x <= std::min(g.nx - 1, cx + 1) && !found; ++x) {
        const auto cell = static_cast<std::size_t>(y * g.nx + x);
        for (std::size_t k = g.begin[cell]; k < g.begin[cell + 1]; ++k) {
          const auto j = static_cast<std::size_t>(g.nodes[k]);
          if (!standing_scratch_[static_cast<std::size_t>(components.label[j])]) continue;
          if (run_.initial_position[j].z() - position[j].z() > drop_threshold_) continue;
          const double reach = (run_.radius[i] + run_.radius[j]) * (1 + options_.contact_tolerance);
          if (!((position[i] - position[j]).squaredNorm() <= reach * reach)) continue;
          HammerEvent ev;
          ev.floor_from = floor;
          ev.floor_hit = floor - 1;
          ev.time = time;
          ev.falling_node = static_cast<int>(i);
          ev.hit_node = static_cast<int>(j);
          hammer_events_.emplace(key, ev);
          found = true;
          break;
        }
      }
    }
  }
}

MechanismReport MechanismDetector::Finish() const {
  MechanismReport r = report_;
  for (const auto& [key, ev] : hammer_events_) {
    HammerEvent out = ev;
    for (std::size_t e = 0; e < run_.NumElements() && report_.available; ++e) {
      const int kind = run_.element_kind[e];
      if ((kind != kBeam && kind != kSlab) || run_.element_storey[e] != ev.floor_hit) continue;
      const double t = failures_.failure_time[e];
      if (t >= ev.time && t <= ev.time + options_.hammer_window && !failures_.IsRemoved(e)) {
        ++out.floor_failures_after;
      }
    }
    r.hammer.push_back(out);
  }
  std::sort(r.hammer.begin(), r.hammer.end(),
            [](const HammerEvent& a, const HammerEvent& b) { return a.time < b.time; });
  return r;
}

}  // namespace rubble::analysis
