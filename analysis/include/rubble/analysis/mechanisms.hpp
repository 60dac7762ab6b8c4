// Detectors for the paper's collapse mechanisms (Sec. "Collapse Mechanisms"), run over the
// frames of a run in time order and over its failure times. All are cues read from the output
// frames and failure times, not proofs of causation; docs/analysis.md says what they can and
// cannot see. They need a generated frame (member kinds, storeys, panels and FrameParams L, H,
// cells); explicit scenes give `available` false. Only base-cutting and hammer run on an
// irregular frame (per-bay widths, per-storey heights, setbacks: no L x L x H grid).
//
// Geometry used below. The removed columns are the column elements removed by the protocol
// (FailureData::IsRemoved), each at grid point (i, j) = round((x, y) / L) of its initial
// midpoint and storey s; its joint B is the grid point at floor s (z = s H) and, since the
// column above hangs from it, at every floor above. The adjacent cells of a removed column are
// the (up to four) cells having (i, j) as a corner; their union is the adjacent footprint (in
// plan, all floors). A point is "in plan within d of P" by horizontal distance.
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
//
// Drag ("lateral impacts between falling rubble and still intact portions of the structure
// ... can destroy the perimeter beams of neighbouring floor slabs"): a beam element of floor f
// (element_kind beam, not removed) fails between frames k and k+1 while, at frame k, it is in
// a standing component, a panel on one of its two sides is standing (more than half of its
// interior slab nodes in standing components and dropped by at most drop_threshold), and a
// sphere j of a non-standing component that has dropped by more than drop_threshold touches
// it laterally: the base-cutting contact rule (r_col the larger radius of the beam's nodes)
// with the contact direction, x_j - closest point, at most 45 degrees from the horizontal
// (rubble landing on the beam from above is the hammer's). Needs a generated frame (L,
// panels).
//
// Elastic wave after a hammer (Fig. figHamm b: the hammer "generates elastic waves that can
// damage the neighbouring floor slabs"): those failures of floor s - 1 in
// [t_hammer, t_hammer + hammer_window], with their plan distances d from the hit area (from
// the element's initial midpoint to the nearest initial position of the floor s - 1 nodes
// touched, by the same rule, at the frames in that window), spread outward when there are at
// least hammer_wave_min_failures of them, the Spearman rank correlation of (failure time, d)
// is at least hammer_wave_correlation (ties get average ranks), and the farthest is at least
// hammer_wave_reach L beyond the hit area (in the neighbouring panels). Needs a generated
// frame (L).
//
// Primary collapse and where it started (Fig. figGlobColl c-e: "a crack propagating from point
// A"). The first failure is the set of non-removed elements whose failure_time is the smallest
// one >= removal_time (all failures without a removal_time; elements failing in the same step
// are reported together). Each is given a point. The points of a removed column at floor f are
// B (its joint) and its neighbouring column joints N = (i +- 1, j), (i, j +- 1) inside the
// frame, each the far end of the beam span B-N. A span's tributary count is the number of
// cells on its two sides that exist (1 on a facade, 2 inside). The paper's beam A-B_A is the
// one "the area that can transfer load to ... is larger": a neighbour N is point A when its
// span has the largest tributary count at B (the interior beam of a facade removal; every
// neighbour of a corner or interior removal), point C otherwise (the facade neighbours of a
// facade removal). A beam or slab element of a floor f >= s whose initial midpoint lies in the
// adjacent footprint is given the nearest of B and the N at f, in plan, when that is within
// point_radius L; anything else (columns, other floors, mid-span, outside) is "other". `span`
// says whether the span through the point (for B: the span nearest the midpoint) is a facade
// or an interior beam, so the other reading (A-B_A along the facade) can be read off it.
// Extent: the primary collapse is local when every non-removed failure with failure_time in
// [t1, t1 + primary_window] (t1 the first failure) has a node in the adjacent footprint
// (closed, in plan), global otherwise; the first failure outside is reported.
//
// Catastrophic wave (Fig. figGlobColl a: "elastic waves inside the floors that can separate
// even distant slabs from the beams"). A separation element is a slab element with one node on
// a beam line (node_kind beam or column) and one interior slab node (node_panel p >= 0); p is
// its panel, the panel's cell is that of the slab node's initial (x, y), its floor the slab
// node's storey. A panel is distant when its cell is not adjacent to any removed column. A
// distant panel is separated in a time window when at least wave_panel_fraction of its
// separation elements fail (non-removed, failure_time >= removal_time) within the window. A
// wave is the first window [t, t + wave_window], t a distant separation failure, in which at
// least wave_min_panels distant panels on at least wave_min_storeys distinct floors are
// separated. Within the default 0.1 s debris falls at most g t^2 / 2 = 5 cm, so damage spread
// that fast and that far went through the structure, not with falling rubble.
//
// Progressive punching (Fig. figGlobColl b: "the floors are progressively punched by the
// columns"). A joint is a column node at floor level (node_kind column, storey f >= 1, initial
// z = f H), at grid point (i, j); the removed columns' joints at and above their floor are
// left out. Its arms are the beam lines from it to the neighbouring grid points in the frame;
// an arm is cut at the first failure_time (>= removal_time, not removed) of a beam element of
// floor f on that line whose nearer node is within punch_radius L of the joint. The floor is
// punched at the joint at t_J, the time its last arm is cut (the floor no longer hangs on that
// column), if at the frame before t_J (t_k < t_J <= t_{k+1}) the joint was still in place (in a
// standing component, dropped by at most drop_threshold): a column standing through the floor,
// not a falling piece broken up. Floor f is punched at the time the punched joints reach
// punch_joint_fraction of its joints (the ceil-th smallest t_J). Progressive punching: at
// least punch_min_storeys floors punched; they are reported in time order with the direction
// of the sequence (downward: each next floor lower; upward; simultaneous; mixed).
//
// Slab tilt in free fall (Fig. figHamm c, d: the slabs fall "almost horizontal for brittle
// structures", "tilted for plastic structures"). A panel is the set of interior slab nodes
// sharing a node_panel id. At a frame it is falling when more than half of its nodes lie in
// one non-standing component (its body) and the body's mean drop z0 - z is in
// (drop_threshold, tilt_max_drop H]: it has come loose and fallen less than that part of a
// storey, so it has not reached the floor below. Its tilt is the angle between the vertical
// and the normal of the body's best-fit plane (the eigenvector of the smallest eigenvalue of
// the covariance of its positions). Reported per panel ever falling: the largest tilt over its
// falling frames with that frame's time and drop; a panel is tilted when that exceeds
// tilt_angle degrees.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "rubble/analysis/components.hpp"
#include "rubble/analysis/failures.hpp"
#include "rubble/engine/run_file.hpp"

namespace rubble::analysis {

struct MechanismOptions {
  double contact_tolerance = 0.1;        // [-] relative slack on r_i + r_j for "touching"
  double hammer_window = 0.2;            // [s] after an impact, for counting floor failures
  int hammer_wave_min_failures = 5;      // failures of the hit floor in the window
  double hammer_wave_correlation = 0.5;  // rank correlation of their times and distances
  double hammer_wave_reach = 0.5;        // [L] the farthest of them at least this far
  // Primary collapse: failures within this long after the first decide local or global [s]
  // (0.2 s: debris has fallen 0.2 m, far from any secondary impact).
  double primary_window = 0.2;
  double point_radius = 0.25;  // [L] a first failure this close in plan to a point is at it
  // Catastrophic wave.
  double wave_window = 0.1;           // [s]
  double wave_panel_fraction = 0.25;  // of a panel's separation elements, failing in the window
  int wave_min_panels = 2;            // distant panels separated in the window
  int wave_min_storeys = 2;           // on this many distinct floors
  // Progressive punching.
  double punch_radius = 0.25;         // [L] an arm is cut this close to the joint
  double punch_joint_fraction = 0.5;  // of a floor's joints punched for the floor to be
  int punch_min_storeys = 2;          // punched floors for progressive punching
  // Slab tilt in free fall.
  double tilt_max_drop = 0.5;  // [H] falling while the mean drop is at most this
  double tilt_angle = 10;      // [deg] a falling panel tilted more than this is "tilted"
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

struct DragEvent {
  int element = -1;               // the failed beam element
  int floor = 0;                  // its element_storey
  double time = 0;                // its failure time [s]
  double frame_time = 0;          // frame at which the contact was seen [s]
  int panel = -1;                 // the standing panel beside it (the first of the two)
  int debris_node = -1;           // a touching falling sphere (the lowest one)
  int debris_fragment_nodes = 0;  // size of its component
};

struct HammerEvent {
  int floor_from = 0;  // floor level s of the falling slab
  int floor_hit = 0;   // s - 1
  double time = 0;     // first frame time with contact [s]
  int falling_node = -1, hit_node = -1;
  int floor_failures_after = 0;  // beam/slab elements of floor s - 1 failing in the window
  // The elastic wave (frames only; see the header comment).
  int hit_nodes = 0;  // floor s - 1 nodes touched in the window (the hit area)
  bool wave = false;
  double wave_correlation = 0;  // rank correlation of time and distance (NaN if < 2 failures)
  double wave_reach = 0;        // plan distance of the farthest of those failures [m]
  double wave_reach_time = 0;   // its failure time [s] (NaN without failures)
};

// A point of Fig. figGlobColl e (see the header comment).
enum class CollapsePoint { kA, kB, kC, kOther };
const char* ToString(CollapsePoint p);  // "A", "B", "C", "other"

// A column removed by the protocol: grid point (i, j) and storey (its joint B at floor storey).
struct RemovedColumn {
  int i = 0, j = 0, storey = 1;
};

// An element failure with its place: kind, storey and initial midpoint.
struct PlacedFailure {
  int element = -1;
  int kind = -1;                 // MemberKind code
  int storey = -1;               // element_storey (the floor of a beam or slab element)
  double time = 0;               // failure_time [s]
  Vec3 position = Vec3::Zero();  // initial midpoint [m]
};

struct FirstFailure {
  PlacedFailure failure;
  CollapsePoint point = CollapsePoint::kOther;
  double point_distance = 0;  // in plan from the midpoint to the point [m]; NaN for other
  bool facade_span = false;   // the span through the point is a facade beam (tributary 1)
};

struct PrimaryCollapse {
  bool available = false;  // a frame with a removed column
  std::vector<RemovedColumn> removed;
  bool started = false;             // some element failed after the removal
  double time = 0;                  // t1, the first failure time [s] (NaN when not started)
  std::vector<FirstFailure> first;  // every element failing at t1, by index
  // The points of `first`: one of "A", "B", "C", "other", or several joined by "+" ("A+B").
  std::string point;
  bool local = false;        // every failure in [t1, t1 + primary_window] touches the footprint
  int window_failures = 0;   // non-removed failures in that window
  int outside_failures = 0;  // of which with no node in the footprint
  std::optional<PlacedFailure> first_outside;  // the earliest of them
};

struct WavePanel {
  int panel = -1, floor = 0, cell_x = 0, cell_y = 0;
  int failures = 0;       // its separation elements failing in the window
  int elements = 0;       // its separation elements
  double first_time = 0;  // its first separation failure in the window [s]
};

struct CatastrophicWave {
  double start = 0, end = 0;      // first and last separation failure of its panels in the window
  std::vector<WavePanel> panels;  // separated distant panels, by floor and panel
  std::vector<int> floors;        // their distinct floors, ascending
  int failures = 0;               // separation failures of those panels in the window
};

struct PunchedFloor {
  int floor = 0;
  double time = 0;         // when its punched joints reached the fraction [s]
  int joints_punched = 0;  // by the end of the run
  int joints = 0;          // joints of the floor counted (removed columns' left out)
};

struct FallingPanel {
  int panel = -1, floor = 0, cell_x = 0, cell_y = 0;
  double first_time = 0;  // its first falling frame [s]
  int frames = 0;         // falling frames seen
  double tilt_deg = 0;    // the largest tilt over them [deg]
  double time = 0;        // frame time of that tilt [s]
  double drop = 0;        // mean drop of its body then [m]
  bool tilted = false;    // tilt_deg > tilt_angle
};

struct MechanismReport {
  bool available = false;  // needs a frame classification
  std::vector<BaseCuttingEvent> base_cutting;
  int base_cut_columns = 0;        // distinct ground-storey columns with a base-cutting event
  int ground_column_failures = 0;  // ground-storey column element failures seen (any cue)
  std::vector<HammerEvent> hammer;
  std::vector<DragEvent> drag;
  int dragged_panels = 0;               // distinct standing panels with a drag event
  int standing_perimeter_failures = 0;  // beam failures beside a standing panel (any cue)
  PrimaryCollapse primary;
  std::optional<CatastrophicWave> wave;
  int distant_separation_failures = 0;       // at distant panels, in all (context for `wave`)
  std::vector<PunchedFloor> punched_floors;  // in time order
  std::string punching_direction;  // "downward", "upward", "simultaneous", "mixed"; "" if < 2
  int frames = 0;
  bool BaseCutting() const { return !base_cutting.empty(); }
  bool Hammer() const { return !hammer.empty(); }
  bool Drag() const { return !drag.empty(); }
  bool Wave() const { return wave.has_value(); }
  bool progressive_punching = false;         // at least punch_min_storeys floors punched
  std::vector<FallingPanel> falling_panels;  // by floor and panel
  int tilted_panels = 0;
  double median_tilt_deg = 0;  // of falling_panels' tilt_deg; NaN when none
  bool Punching() const { return progressive_punching; }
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
  void CheckJointsInPlace(double time, double next_time, const Components& components,
                          const std::vector<Vec3>& position);
  void DetectDrag(double time, double next_time, const Components& components,
                  const std::vector<Vec3>& position);
  void DetectTilt(double time, const Components& components, const std::vector<Vec3>& position);
  void SetUpFrameGeometry();
  // True when (x, y) lies in the closed adjacent footprint (slack `tol` [m]).
  bool InFootprint(double x, double y, double tol) const;
  FirstFailure Place(std::size_t e) const;
  PlacedFailure Failure(std::size_t e) const;
  bool CountsAfterRemoval(std::size_t e) const;  // failed, not removed, at or after removal
  void FindPrimary(MechanismReport& r) const;
  void FindWave(MechanismReport& r) const;
  void FindPunching(MechanismReport& r) const;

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
  std::map<std::pair<int, int>, std::set<std::int32_t>> hammer_hits_;  // in hammer_window
  std::vector<char> standing_scratch_;
  // Frame geometry for the primary collapse, wave and punching (SetUpFrameGeometry).
  bool geometry_ = false;  // a regular frame with L, H > 0 and cells
  double L_ = 0, H_ = 0;
  int nx_ = 0, ny_ = 0;
  std::vector<RemovedColumn> removed_;
  std::vector<char> adjacent_cell_;  // [cy * nx + cx]
  // Punching: joints with their punch time t_J (+inf when an arm is never cut).
  struct Joint {
    int node = -1, floor = 0, i = 0, j = 0;
    double punched = kInf;
    bool in_place = false;  // at the frame before t_J
  };
  std::vector<Joint> joints_;
  std::vector<std::pair<double, int>> joint_order_;  // (t_J, joint) for finite t_J, sorted
  std::size_t next_joint_ = 0;
  // Tilt: interior slab nodes per panel, and what was seen of each panel falling.
  struct PanelTrack {
    std::vector<std::int32_t> nodes;
    FallingPanel seen;
  };
  std::map<int, PanelTrack> panels_;
  std::vector<int> label_scratch_;
  // Drag: beam elements sorted by failure time, with the panels on their two sides (-1: none).
  struct BeamFailure {
    double time = 0;
    int element = -1;
    int panel[2] = {-1, -1};
  };
  std::vector<BeamFailure> beam_failures_;
  std::size_t next_beam_failure_ = 0;
  std::set<int> dragged_panels_;
};

}  // namespace rubble::analysis
