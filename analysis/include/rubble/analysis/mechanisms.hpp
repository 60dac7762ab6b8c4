// Detectors for two of the paper's collision-driven mechanisms (Sec. "Collapse Mechanisms"),
// run over the frames of a run in time order. Both are cues read from the output frames, not
// proofs of causation; docs/analysis.md says what they can and cannot see.
//
// Base-cutting ("the rubble stacking on the ground ... can cut the neighbouring columns at the
// base"): a column element of the ground storey (element_kind column, element_storey 1)
// fails between frames k and k+1 (failure_time in (t_k, t_{k+1}], removed elements excluded)
// while, at frame k, some sphere j touches it:
//   |x_j - closest point of the element's segment| <= (r_j + r_col) (1 + contact_tolerance),
// where j belongs to a fragment (a non-standing component other than the column's) whose
// lowest sphere touches the ground (same rule as FragmentOptions::ground_tolerance).
//
// Hammer ("the portion of structure above the removed column undergoes free fall and collides
// with the floor slabs below"): at some frame a slab node of floor s >= 2 that has dropped by
// more than drop_threshold touches (same contact rule) a slab or beam node of floor s - 1 that
// is still in place (in a standing component and dropped by at most drop_threshold). The first
// such frame is reported per floor pair, with the failures of floor s - 1's beam and slab
// elements in the following hammer_window seconds (the damage the impact may have caused).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "rubble/analysis/components.hpp"
#include "rubble/analysis/failures.hpp"
#include "rubble/engine/run_file.hpp"

namespace rubble::analysis {

struct MechanismOptions {
  double contact_tolerance = 0.1;  // [-] relative slack on r_i + r_j for "touching"
  double hammer_window = 0.2;      // [s] after an impact, for counting floor failures
  bool IsValid(std::string* error) const;
};

struct BaseCuttingEvent {
  int element = -1;               // the failed ground-storey column element
  double time = 0;                // its failure time [s]
  double frame_time = 0;          // frame at which the contact was seen [s]
  int rubble_node = -1;           // a touching sphere (the lowest one)
  int rubble_fragment_nodes = 0;  // size of its fragment
  double contact_height = 0;      // z of rubble_node [m]
};

struct HammerEvent {
  int floor_from = 0;  // floor level s of the falling slab
  int floor_hit = 0;   // s - 1
  double time = 0;     // first frame time with contact [s]
  int falling_node = -1, hit_node = -1;
  int floor_failures_after = 0;  // beam/slab elements of floor s - 1 failing in the window
};

struct MechanismReport {
  bool available = false;  // needs a frame classification
  std::vector<BaseCuttingEvent> base_cutting;
  int base_cut_columns = 0;        // distinct ground-storey columns with a base-cutting event
  int ground_column_failures = 0;  // ground-storey column element failures seen (any cue)
  std::vector<HammerEvent> hammer;
  int frames = 0;
  bool BaseCutting() const { return !base_cutting.empty(); }
  bool Hammer() const { return !hammer.empty(); }
};

class MechanismDetector {
 public:
  // `failures` and `run` must outlive the detector. ground_tolerance as in FragmentOptions.
  MechanismDetector(const RunStatic& run, const FailureData& failures, double drop_threshold,
                    double ground_tolerance, const MechanismOptions& options);
  // Feed every frame in time order; next_time is the following frame's time (+inf for the last).
  void Observe(double time, double next_time, const Components& components,
               const std::vector<Vec3>& position);
  MechanismReport Finish() const;

 private:
  void DetectBaseCutting(double time, double next_time, const Components& components,
                         const std::vector<Vec3>& position);
  void DetectHammer(double time, const Components& components, const std::vector<Vec3>& position);

  const RunStatic& run_;
  const FailureData& failures_;
  double drop_threshold_, ground_tolerance_;
  MechanismOptions options_;
  MechanismReport report_;
  double max_radius_ = 0;
  // Ground-storey column elements sorted by failure time (removed ones excluded).
  std::vector<std::pair<double, int>> ground_column_failures_;
  std::size_t next_ground_failure_ = 0;
  std::map<std::pair<long, long>, int> cut_columns_;
  // Hammer: per floor, a static 2-D grid of its slab/beam nodes over their initial (x, y).
  struct FloorGrid {
    double x0 = 0, y0 = 0, cell = 1;
    long nx = 0, ny = 0;
    std::vector<std::size_t> begin;
    std::vector<std::int32_t> nodes;
  };
  std::map<int, FloorGrid> floor_grid_;
  std::vector<std::int32_t> hammer_candidates_;  // slab nodes of floors >= 2
  std::map<std::pair<int, int>, HammerEvent> hammer_events_;
  std::vector<char> standing_scratch_;
};

}  // namespace rubble::analysis
