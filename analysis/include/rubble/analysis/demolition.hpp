// Demolition ratio DR: the fraction of floor (slab panel) area lost (paper, Sec. "Phase
// diagram of final states": "the fraction of lost living space").
//
// Rule (docs/analysis.md, "Demolition ratio"). A slab panel is the set of interior slab nodes
// that share a node_panel id (the frame generator gives every L x L cell of every floor one
// id). An interior slab node is lost at an instant when
//   - its component is not standing (it is part of a fragment), or
//   - it has dropped more than drop_threshold below its initial height: z0 - z > drop_threshold.
// A panel is lost when more than lost_fraction (default one half: a strict majority) of its
// nodes are lost. DR is the lost panels' area over the panels' area, per storey and in total:
// the panels of a regular frame all have area L^2, so there it is the number of lost panels over
// the number of panels; an irregular frame's panel (i, j) has area bay_x[i] bay_y[j].
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "rubble/analysis/components.hpp"
#include "rubble/engine/run_file.hpp"

namespace rubble::analysis {

// Fraction of the storey height H used when drop_threshold is not given, and the absolute
// value used when the run has no frame parameters.
inline constexpr double kDefaultDropFractionOfH = 1.0 / 6.0;  // 0.5 m for H = 3 m
inline constexpr double kDefaultDropThreshold = 0.5;          // [m]

struct DemolitionOptions {
  std::optional<double> drop_threshold;  // [m]; default kDefaultDropFractionOfH * H (the
                                         // lowest storey height of an irregular frame)
  double lost_fraction = 0.5;            // panel lost when its lost-node share exceeds this
  bool IsValid(std::string* error) const;
  // drop_threshold or its default for `run`.
  double DropThreshold(const RunStatic& run) const;
};

struct DemolitionState {
  double total = 0;                // DR over all panels [-]
  std::vector<double> per_storey;  // DR of each storey in DemolitionCalculator::Storeys()
  std::vector<int> lost_per_storey;
  std::vector<char> panel_lost;  // per panel, in DemolitionCalculator::PanelIds() order
  int lost_panels = 0;
  double lost_area = 0;  // [m^2], NaN without frame parameters
};

// Precomputes the panels of a run once; Evaluate is then O(interior slab nodes) and allocates
// nothing after the first call with a given state. Not thread-safe (keeps a scratch buffer).
class DemolitionCalculator {
 public:
  // Throws InputError when the options are invalid or the classification arrays are
  // inconsistent. A run without panels (explicit scene, or slab grid too coarse for interior
  // nodes) gives Available() == false.
  DemolitionCalculator(const RunStatic& run, const DemolitionOptions& options);

  bool Available() const { return !panel_ids_.empty(); }
  const std::vector<std::int32_t>& PanelIds() const { return panel_ids_; }
  const std::vector<std::int32_t>& PanelStorey() const { return panel_storey_; }
  const std::vector<std::int32_t>& Storeys() const { return storeys_; }  // ascending
  const std::vector<int>& PanelsPerStorey() const { return panels_per_storey_; }
  double DropThreshold() const { return drop_threshold_; }
  // L^2 of a regular frame; NaN without frame parameters or when the panels differ in area
  double PanelArea() const { return panel_area_; }
  // Each panel's area, in PanelIds() order [m^2] (NaN without frame parameters)
  const std::vector<double>& PanelAreas() const { return panel_areas_; }

  // DR at an instant with the given components and node positions.
  void Evaluate(const Components& components, const std::vector<Vec3>& position,
                DemolitionState& state);

 private:
  std::vector<std::int32_t> panel_ids_, panel_storey_, storeys_;
  std::vector<int> panel_storey_index_, panels_per_storey_;
  std::vector<std::size_t> panel_begin_;  // CSR offsets into panel_nodes_
  std::vector<std::int32_t> panel_nodes_;
  std::vector<double> panel_node_z0_;
  std::vector<double> panel_areas_;
  // DR's weight of each panel (1 in a regular frame, its area in an irregular one) and their
  // sum per storey and in total.
  std::vector<double> panel_weight_, storey_weight_;
  double total_weight_ = 0;
  double drop_threshold_ = 0, lost_fraction_ = 0.5, panel_area_ = 0;
  std::size_t num_nodes_ = 0;
  std::vector<char> standing_scratch_;
};

}  // namespace rubble::analysis
