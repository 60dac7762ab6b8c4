// Demolition ratio from panel node states (see demolition.hpp).
#include "rubble/analysis/demolition.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "rubble/engine/frame.hpp"
#include "rubble/engine/scene.hpp"

namespace rubble::analysis {

bool DemolitionOptions::IsValid(std::string* error) const {
  if (drop_threshold && !(std::isfinite(*drop_threshold) && *drop_threshold > 0)) {
    if (error)
      *error = "drop threshold must be finite and > 0 m, got " + FormatNumber(*drop_threshold);
    return false;
  }
  if (!(lost_fraction >= 0 && lost_fraction < 1)) {
    if (error) *error = "lost fraction must be in [0, 1), got " + FormatNumber(lost_fraction);
    return false;
  }
  return true;
}

double DemolitionOptions::DropThreshold(const RunStatic& run) const {
  if (drop_threshold) return *drop_threshold;
  if (run.has_frame && IsRegularFrame(run.frame) && run.frame.H > 0) {
    return kDefaultDropFractionOfH * run.frame.H;
  }
  if (run.has_frame) {
    const std::vector<double> h = ComputeFrameGeometry(run.frame).storey_height;
    const double lowest = h.empty() ? 0.0 : *std::min_element(h.begin(), h.end());
    if (lowest > 0) return kDefaultDropFractionOfH * lowest;
  }
  return kDefaultDropThreshold;
}

DemolitionCalculator::DemolitionCalculator(const RunStatic& run, const DemolitionOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  drop_threshold_ = options.DropThreshold(run);
  lost_fraction_ = options.lost_fraction;
  num_nodes_ = run.NumNodes();
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  const bool regular = !run.has_frame || IsRegularFrame(run.frame);
  panel_area_ = run.has_frame && regular ? run.frame.L * run.frame.L : kNaN;
  if (run.node_panel.empty()) return;
  if (run.node_panel.size() != num_nodes_ || run.node_storey.size() != num_nodes_ ||
      run.initial_position.size() != num_nodes_) {
    throw InputError("demolition ratio: node_panel, node_storey and initial positions must have " +
                     std::to_string(num_nodes_) + " entries");
  }
  // Group nodes by panel id (ids need not be dense).
  std::map<std::int32_t, std::vector<std::int32_t>> nodes_of_panel;
  for (std::size_t i = 0; i < num_nodes_; ++i) {
    if (run.node_panel[i] >= 0)
      nodes_of_panel[run.node_panel[i]].push_back(static_cast<std::int32_t>(i));
  }
  panel_begin_.push_back(0);
  for (const auto& [id, nodes] : nodes_of_panel) {
    panel_ids_.push_back(id);
    // The panel's storey: the most common node_storey among its nodes (they all agree in a
    // generated frame).
    std::map<std::int32_t, int> votes;
    for (std::int32_t i : nodes) ++votes[run.node_storey[static_cast<std::size_t>(i)]];
    const auto best =
        std::max_element(votes.begin(), votes.end(),
                         [](const auto& a, const auto& b) { return a.second < b.second; });
    panel_storey_.push_back(best->first);
    for (std::int32_t i : nodes) {
      panel_nodes_.push_back(i);
      panel_node_z0_.push_back(run.initial_position[static_cast<std::size_t>(i)].z());
    }
    panel_begin_.push_back(panel_nodes_.size());
  }
  const FrameGeometry geometry = ComputeFrameGeometry(run.frame);
  for (std::int32_t id : panel_ids_) {
    panel_areas_.push_back(!run.has_frame ? kNaN
                           : regular      ? panel_area_
                                          : rubble::PanelArea(geometry, id));
    panel_weight_.push_back(regular ? 1.0 : panel_areas_.back());
  }
  storeys_ = panel_storey_;
  std::sort(storeys_.begin(), storeys_.end());
  storeys_.erase(std::unique(storeys_.begin(), storeys_.end()), storeys_.end());
  panels_per_storey_.assign(storeys_.size(), 0);
  storey_weight_.assign(storeys_.size(), 0.0);
  for (std::size_t p = 0; p < panel_storey_.size(); ++p) {
    const std::int32_t s = panel_storey_[p];
    const auto k =
        static_cast<int>(std::lower_bound(storeys_.begin(), storeys_.end(), s) - storeys_.begin());
    panel_storey_index_.push_back(k);
    ++panels_per_storey_[static_cast<std::size_t>(k)];
    storey_weight_[static_cast<std::size_t>(k)] += panel_weight_[p];
    total_weight_ += panel_weight_[p];
  }
}

void DemolitionCalculator::Evaluate(const Components& components, const std::vector<Vec3>& position,
                                    DemolitionState& state) {
  if (components.label.size() != num_nodes_ || position.size() != num_nodes_) {
    throw InputError("demolition ratio: components or positions do not have " +
                     std::to_string(num_nodes_) + " nodes");
  }
  standing_scratch_.assign(static_cast<std::size_t>(components.count), 0);
  for (int c : components.standing) standing_scratch_[static_cast<std::size_t>(c)] = 1;

  const std::size_t num_panels = panel_ids_.size();
  state.panel_lost.assign(num_panels, 0);
  state.lost_per_storey.assign(storeys_.size(), 0);
  state.per_storey.assign(storeys_.size(), 0.0);
  state.lost_panels = 0;
  double lost_weight = 0, lost_area = 0;
  for (std::size_t p = 0; p < num_panels; ++p) {
    int lost = 0;
    for (std::size_t k = panel_begin_[p]; k < panel_begin_[p + 1]; ++k) {
      const auto i = static_cast<std::size_t>(panel_nodes_[k]);
      const bool standing = standing_scratch_[static_cast<std::size_t>(components.label[i])] != 0;
      const bool dropped = panel_node_z0_[k] - position[i].z() > drop_threshold_;
      lost += (!standing || dropped) ? 1 : 0;
    }
    const auto n = static_cast<double>(panel_begin_[p + 1] - panel_begin_[p]);
    if (lost > lost_fraction_ * n) {
      state.panel_lost[p] = 1;
      ++state.lost_panels;
      ++state.lost_per_storey[static_cast<std::size_t>(panel_storey_index_[p])];
      state.per_storey[static_cast<std::size_t>(panel_storey_index_[p])] += panel_weight_[p];
      lost_weight += panel_weight_[p];
      lost_area += panel_areas_[p];
    }
  }
  for (std::size_t s = 0; s < storeys_.size(); ++s) state.per_storey[s] /= storey_weight_[s];
  state.total =
      num_panels > 0 ? lost_weight / total_weight_ : std::numeric_limits<double>::quiet_NaN();
  // A regular frame's lost area as the count times L^2.
  state.lost_area = std::isnan(panel_area_) ? lost_area : state.lost_panels * panel_area_;
}

}  // namespace rubble::analysis
