// Mechanism detectors on hand-made frames (base-cutting, hammer) and on generated frames with
// hand-set failure times (primary collapse, catastrophic wave, progressive punching).
#include "rubble/analysis/mechanisms.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>

#include "analysis/test_runs.hpp"
#include "rubble/analysis/report.hpp"
#include "rubble/engine/frame.hpp"
#include "rubble/engine/model.hpp"

namespace rubble::analysis {
namespace {

using testing::MakeFrame;
using testing::RunBuilder;

constexpr double kDrop = 0.5;
constexpr double kGroundTolerance = 0.1;

// One ground-storey column (two elements, clamped base) and one loose sphere at `rubble`.
struct ColumnScene {
  RunStatic run;
  std::vector<double> failure_time;
  explicit ColumnScene(const Vec3& rubble) {
    RunBuilder b;
    FrameParams p;
    p.cells_x = p.cells_y = p.storeys = 1;
    b.SetFrame(p);
    b.AddNode({0, 0, 0}, 50, 0.15, Support::kClamped, MemberKind::kColumn, 1);
    b.AddNode({0, 0, 1.5}, 50, 0.15, Support::kFree, MemberKind::kColumn, 1);
    b.AddNode({0, 0, 3.0}, 50, 0.15, Support::kFree, MemberKind::kColumn, 1);
    b.AddNode(rubble, 20, 0.2, Support::kFree, MemberKind::kSlab, 1);
    b.AddElement(0, 1, MemberKind::kColumn, 1);
    b.AddElement(1, 2, MemberKind::kColumn, 1);
    run = b.Build();
    failure_time = {0.7, kInf};
  }
  MechanismReport Detect() const {
    const FailureData data{failure_time, {}, std::nullopt};
    MechanismDetector detector(run, data, kDrop, kGroundTolerance, {});
    const double times[2] = {0.5, 1.0};
    for (int k = 0; k < 2; ++k) {
      const Frame f = MakeFrame(run, times[k], failure_time);
      detector.Observe(f.time, k == 0 ? times[1] : kInf, FindComponents(run, failure_time, f.time),
                       f.position);
    }
    return detector.Finish();
  }
};

TEST(BaseCutting, GroundedRubbleTouchingAFailingGroundColumnIsDetected) {
  const MechanismReport r = ColumnScene({0.3, 0, 0.2}).Detect();
  ASSERT_TRUE(r.available);
  EXPECT_EQ(r.ground_column_failures, 1);
  ASSERT_EQ(r.base_cutting.size(), 1u);
  EXPECT_EQ(r.base_cutting[0].element, 0);
  EXPECT_DOUBLE_EQ(r.base_cutting[0].time, 0.7);
  EXPECT_DOUBLE_EQ(r.base_cutting[0].frame_time, 0.5);  // seen just before the failure
  EXPECT_EQ(r.base_cutting[0].rubble_node, 3);
  EXPECT_EQ(r.base_cut_columns, 1);
}

TEST(BaseCutting, RubbleOutOfContactOrInTheAirIsNot) {
  EXPECT_FALSE(ColumnScene({1.0, 0, 0.2}).Detect().BaseCutting());
  EXPECT_FALSE(ColumnScene({0.3, 0, 1.0}).Detect().BaseCutting());
}

// Floor 1 slab node tied to a clamped anchor; floor 2 slab node falling onto it.
TEST(Hammer, FallingSlabTouchingTheFloorBelowIsDetected) {
  RunBuilder b;
  FrameParams p;
  p.cells_x = p.cells_y = 1;
  p.storeys = 2;
  b.SetFrame(p);
  const int anchor = b.AddNode({0, 0, 3}, 50, 0.15, Support::kClamped, MemberKind::kColumn, 1);
  const int below = b.AddNode({2, 2, 3}, 20, 0.2, Support::kFree, MemberKind::kSlab, 1, 0);
  const int below2 = b.AddNode({2.5, 2, 3}, 20, 0.2, Support::kFree, MemberKind::kSlab, 1, 0);
  const int above = b.AddNode({2, 2, 6}, 20, 0.2, Support::kFree, MemberKind::kSlab, 2, 1);
  b.AddElement(anchor, below, MemberKind::kBeam, 1);
  const int slab = b.AddElement(below, below2, MemberKind::kSlab, 1);
  const RunStatic run = b.Build();
  std::vector<double> failure_time(run.NumElements(), kInf);
  failure_time[slab] = 1.1;  // fails 0.1 s after the impact
  const FailureData data{failure_time, {}, std::nullopt};
  MechanismDetector detector(run, data, kDrop, kGroundTolerance, {});

  Frame f = MakeFrame(run, 0.5, failure_time);
  f.position[above].z() = 4.5;  // falling, not yet in contact
  detector.Observe(0.5, 1.0, FindComponents(run, failure_time, 0.5), f.position);
  f.time = 1.0;
  f.position[above].z() = 3.0 + 0.4;  // touching: centre distance 0.4 = r + r
  detector.Observe(1.0, kInf, FindComponents(run, failure_time, 1.0), f.position);
  const MechanismReport r = detector.Finish();
  ASSERT_EQ(r.hammer.size(), 1u);
  EXPECT_EQ(r.hammer[0].floor_from, 2);
  EXPECT_EQ(r.hammer[0].floor_hit, 1);
  EXPECT_DOUBLE_EQ(r.hammer[0].time, 1.0);
  EXPECT_EQ(r.hammer[0].falling_node, above);
  EXPECT_EQ(r.hammer[0].hit_node, below);
  EXPECT_EQ(r.hammer[0].floor_failures_after, 1);
}

TEST(Mechanisms, ExplicitScenesAreNotAvailable) {
  RunBuilder b;
  b.AddNode({0, 0, 0}, 1);
  const RunStatic run = b.Build();
  const FailureData data{{}, {}, std::nullopt};
  MechanismDetector detector(run, data, kDrop, kGroundTolerance, {});
  EXPECT_FALSE(detector.Finish().available);
}

}  // namespace
}  // namespace rubble::analysis

namespace rubble::analysis {
namespace {

TEST(Mechanisms, NonFinitePositionsAreNoContact) {
  ColumnScene scene({0.3, 0, 0.2});
  const FailureData data{scene.failure_time, {}, std::nullopt};
  MechanismDetector detector(scene.run, data, kDrop, kGroundTolerance, {});
  Frame f = MakeFrame(scene.run, 0.5, scene.failure_time);
  f.position[3] = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());
  detector.Observe(0.5, 1.0, FindComponents(scene.run, scene.failure_time, 0.5), f.position);
  EXPECT_FALSE(detector.Finish().BaseCutting());
}

}  // namespace
}  // namespace rubble::analysis

namespace rubble::analysis {
namespace {

// A frame of the generator (cells_x x cells_y cells, `storeys` storeys, L = 4 m, H = 3 m, 4
// elements per span, so slab and beam elements are 1 m long and each panel has 3 x 3 interior
// slab nodes and 12 separation elements), its static part as the engine writes it, and failure
// times set by hand. The default removal is the central column of the y = 0 facade, storey 1,
// at t = 0.1 s: B = (4, 0), its neighbours (0, 0) and (8, 0) along the facade (point C) and
// (4, 4) inside (point A); the adjacent cells are (0, 0) and (1, 0).
struct GeneratedFrame {
  static constexpr double kRemoval = 0.1;
  static constexpr double kL = 4, kH = 3;
  Scene scene;
  RunStatic run;
  std::vector<double> failure_time;
  std::vector<std::int8_t> cause;
  explicit GeneratedFrame(int cells_x = 2, int cells_y = 2, int storeys = 3,
                          int removed_storey = 1) {
    FrameParams p;
    p.cells_x = cells_x;
    p.cells_y = cells_y;
    p.storeys = storeys;
    p.L = kL;
    p.H = kH;
    p.n_beam = 4;
    p.n_column = 1;
    GenerateFrame(p, scene);
    Model(scene).FillRunStatic(run);
    run.dt = 1e-5;
    failure_time.assign(run.NumElements(), kInf);
    cause.assign(run.NumElements(), 0);
    for (int e : ColumnElements(scene, 1, 0, removed_storey)) {
      failure_time[static_cast<std::size_t>(e)] = kRemoval;
      cause[static_cast<std::size_t>(e)] = 4;
    }
  }
  // The element joining the nodes at (x0, y0) and (x1, y1) of floor `floor`.
  int Element(int floor, double x0, double y0, double x1, double y1) const {
    const Vec3 a(x0, y0, floor * kH), b(x1, y1, floor * kH);
    for (std::size_t e = 0; e < run.NumElements(); ++e) {
      const Vec3& p = run.initial_position[static_cast<std::size_t>(run.connectivity[2 * e])];
      const Vec3& q = run.initial_position[static_cast<std::size_t>(run.connectivity[2 * e + 1])];
      if (((p - a).norm() < 1e-9 && (q - b).norm() < 1e-9) ||
          ((p - b).norm() < 1e-9 && (q - a).norm() < 1e-9)) {
        return static_cast<int>(e);
      }
    }
    ADD_FAILURE() << "no element (" << x0 << ", " << y0 << ") - (" << x1 << ", " << y1
                  << ") on floor " << floor;
    return 0;
  }
  int Node(const Vec3& x) const {
    for (std::size_t i = 0; i < run.NumNodes(); ++i) {
      if ((run.initial_position[i] - x).norm() < 1e-9) return static_cast<int>(i);
    }
    ADD_FAILURE() << "no node at " << x.transpose();
    return 0;
  }
  void Fail(int e, double t) {
    failure_time[static_cast<std::size_t>(e)] = t;
    cause[static_cast<std::size_t>(e)] = 3;
  }
  // Cuts every beam arm of the joint (i, j) of `floor` next to the joint at time t.
  void Punch(int floor, int i, int j, double t) {
    const double x = i * kL, y = j * kL;
    if (i > 0) Fail(Element(floor, x, y, x - 1, y), t);
    if (i < run.frame.cells_x) Fail(Element(floor, x, y, x + 1, y), t);
    if (j > 0) Fail(Element(floor, x, y, x, y - 1), t);
    if (j < run.frame.cells_y) Fail(Element(floor, x, y, x, y + 1), t);
  }
  // Runs the detector over frames at t = 0, 0.2, ..., 1.0 with the initial positions, `moved`
  // applied to each frame.
  MechanismReport Detect(const MechanismOptions& options = {},
                         const std::function<void(Frame&)>& moved = {}) const {
    const FailureData data{failure_time, cause, kRemoval};
    MechanismDetector detector(run, data, kDrop, kGroundTolerance, options);
    constexpr int kFrames = 6;
    for (int k = 0; k < kFrames; ++k) {
      const double t = 0.2 * k;
      Frame f = MakeFrame(run, t, failure_time);
      if (moved) moved(f);
      detector.Observe(t, k + 1 < kFrames ? 0.2 * (k + 1) : kInf,
                       FindComponents(run, failure_time, t), f.position);
    }
    return detector.Finish();
  }
};

// --- Primary collapse -----------------------------------------------------------------------

TEST(PrimaryCollapse, FirstCrackAtTheInteriorBeamEndNextToTheRemovedColumnIsPointA) {
  GeneratedFrame g;
  const int a = g.Element(1, 4, 4, 4, 3);  // beam x = 4 at the interior column (4, 4)
  g.Fail(a, 0.3);
  g.Fail(g.Element(1, 4, 0, 4, 1), 0.35);  // the same beam at B
  g.Fail(g.Element(2, 1, 1, 1, 2), 0.45);  // a slab element of cell (0, 0), floor 2
  const MechanismReport r = g.Detect();
  const PrimaryCollapse& p = r.primary;
  ASSERT_TRUE(p.available);
  ASSERT_EQ(p.removed.size(), 1u);
  EXPECT_EQ(p.removed[0].i, 1);
  EXPECT_EQ(p.removed[0].j, 0);
  EXPECT_EQ(p.removed[0].storey, 1);
  ASSERT_TRUE(p.started);
  EXPECT_DOUBLE_EQ(p.time, 0.3);
  ASSERT_EQ(p.first.size(), 1u);
  EXPECT_EQ(p.first[0].failure.element, a);
  EXPECT_EQ(p.first[0].failure.kind, static_cast<int>(MemberKind::kBeam));
  EXPECT_EQ(p.first[0].failure.storey, 1);
  EXPECT_DOUBLE_EQ(p.first[0].failure.time, 0.3);
  EXPECT_NEAR(p.first[0].failure.position.y(), 3.5, 1e-9);
  EXPECT_EQ(p.first[0].point, CollapsePoint::kA);
  EXPECT_NEAR(p.first[0].point_distance, 0.5, 1e-9);
  EXPECT_FALSE(p.first[0].facade_span);  // the interior beam: two cells load it
  EXPECT_EQ(p.point, "A");
  EXPECT_TRUE(p.local);
  EXPECT_EQ(p.window_failures, 3);
  EXPECT_EQ(p.outside_failures, 0);
}

// Where each first failure is classified, one run per element.
TEST(PrimaryCollapse, PointsBAndCAndOtherAreTheOtherEndsAndTheRest) {
  struct Case {
    int floor;
    double x0, y0, x1, y1;
    CollapsePoint point;
    bool facade;
    double radius = 0.25;
  };
  const Case cases[] = {
      {1, 4, 0, 3, 0, CollapsePoint::kB, true},        // facade beam at B
      {3, 4, 0, 4, 1, CollapsePoint::kB, false},       // interior beam at B, top floor
      {1, 0, 0, 1, 0, CollapsePoint::kC, true},        // facade beam at the corner column
      {2, 8, 0, 7, 0, CollapsePoint::kC, true},        // the other facade neighbour
      {2, 3, 3, 4, 3, CollapsePoint::kOther, false},   // slab element at A: 1.12 m away
      {2, 3, 3, 4, 3, CollapsePoint::kA, false, 0.3},  // ... within 0.3 L
      {1, 4, 1, 4, 2, CollapsePoint::kOther, false},   // mid-span: 1.5 m from B, 2.5 m from A
      {1, 0, 4, 1, 4, CollapsePoint::kOther, false},   // beam y = 4 at (0, 4): not a point
      {1, 8, 4, 8, 5, CollapsePoint::kOther, false},   // outside the adjacent cells
  };
  for (const Case& c : cases) {
    GeneratedFrame g;
    const int e = g.Element(c.floor, c.x0, c.y0, c.x1, c.y1);
    g.Fail(e, 0.3);
    MechanismOptions o;
    o.point_radius = c.radius;
    const PrimaryCollapse p = g.Detect(o).primary;
    ASSERT_EQ(p.first.size(), 1u);
    EXPECT_EQ(p.first[0].failure.element, e);
    EXPECT_EQ(p.first[0].failure.storey, c.floor);
    EXPECT_EQ(p.first[0].point, c.point) << c.x0 << "," << c.y0 << " - " << c.x1 << "," << c.y1;
    EXPECT_EQ(p.first[0].facade_span, c.facade) << c.x0 << "," << c.y0;
    EXPECT_EQ(p.point, ToString(c.point));
  }
  // A ground-storey column next to the removed one is "other" too.
  GeneratedFrame g;
  const int column = ColumnElements(g.scene, 0, 0, 1)[0];
  g.Fail(column, 0.3);
  const PrimaryCollapse p = g.Detect().primary;
  ASSERT_EQ(p.first.size(), 1u);
  EXPECT_EQ(p.first[0].failure.kind, static_cast<int>(MemberKind::kColumn));
  EXPECT_EQ(p.first[0].point, CollapsePoint::kOther);
  EXPECT_TRUE(std::isnan(p.first[0].point_distance));
}

TEST(PrimaryCollapse, SimultaneousFirstFailuresAreReportedTogether) {
  GeneratedFrame g;
  const int c_left = g.Element(1, 0, 0, 1, 0), c_right = g.Element(1, 8, 0, 7, 0);
  const int b = g.Element(1, 4, 0, 3, 0);
  g.Fail(c_left, 0.3);
  g.Fail(c_right, 0.3);
  g.Fail(b, 0.3 + 1e-5);  // one step later: not part of the first failure
  PrimaryCollapse p = g.Detect().primary;
  ASSERT_EQ(p.first.size(), 2u);
  EXPECT_EQ(p.point, "C");
  g.Fail(b, 0.3);
  p = g.Detect().primary;
  ASSERT_EQ(p.first.size(), 3u);
  EXPECT_EQ(p.point, "B+C");
}

TEST(PrimaryCollapse, FailuresOutsideTheAdjacentCellsWithinTheWindowMakeItGlobal) {
  GeneratedFrame g;
  g.Fail(g.Element(1, 4, 4, 4, 3), 0.3);
  const int far = g.Element(2, 5, 5, 6, 5);  // slab element inside cell (1, 1), floor 2
  g.Fail(far, 0.45);
  MechanismReport r = g.Detect();
  EXPECT_FALSE(r.primary.local);
  EXPECT_EQ(r.primary.window_failures, 2);
  EXPECT_EQ(r.primary.outside_failures, 1);
  ASSERT_TRUE(r.primary.first_outside.has_value());
  EXPECT_EQ(r.primary.first_outside->element, far);
  EXPECT_DOUBLE_EQ(r.primary.first_outside->time, 0.45);
  EXPECT_EQ(r.primary.first_outside->storey, 2);

  // After the window (0.2 s), the same failure is secondary: the primary collapse was local.
  g.Fail(far, 0.3 + 0.25);
  r = g.Detect();
  EXPECT_TRUE(r.primary.local);
  EXPECT_EQ(r.primary.window_failures, 1);
  EXPECT_FALSE(r.primary.first_outside.has_value());

  // A slab element of a far panel hanging on the footprint's boundary beam is local.
  g.Fail(far, kInf);
  g.Fail(g.Element(1, 1, 4, 1, 5), 0.4);  // cell (0, 1) on the beam y = 4
  EXPECT_TRUE(g.Detect().primary.local);
}

TEST(PrimaryCollapse, NoFailureAfterTheRemovalIsNotStarted) {
  GeneratedFrame g;
  g.Fail(g.Element(1, 4, 4, 4, 3), 0.05);  // before the removal: a service-load failure
  const PrimaryCollapse p = g.Detect().primary;
  EXPECT_TRUE(p.available);
  EXPECT_FALSE(p.started);
  EXPECT_TRUE(std::isnan(p.time));
  EXPECT_TRUE(p.first.empty());
  EXPECT_EQ(p.window_failures, 0);
}

TEST(PrimaryCollapse, AFrameWithoutRemovedColumnIsNotAvailable) {
  GeneratedFrame g;
  for (std::int8_t& c : g.cause) c = c == 4 ? 0 : c;
  for (double& t : g.failure_time) t = kInf;
  g.Fail(g.Element(1, 4, 4, 4, 3), 0.3);
  const FailureData data{g.failure_time, g.cause, std::nullopt};
  MechanismDetector detector(g.run, data, kDrop, kGroundTolerance, {});
  const MechanismReport r = detector.Finish();
  EXPECT_TRUE(r.available);
  EXPECT_FALSE(r.primary.available);
  EXPECT_FALSE(r.primary.started);
}

// --- Catastrophic wave ----------------------------------------------------------------------

// Fails `count` separation elements of the panel of cell (cx, cy) on `floor` at t, t + dt, ...
// (the slab elements from the beam y = cy L into the panel, then from the beam x = cx L).
void SeparatePanel(GeneratedFrame& g, int floor, int cx, int cy, int count, double t,
                   double dt = 0.01) {
  const double x0 = cx * GeneratedFrame::kL, y0 = cy * GeneratedFrame::kL;
  for (int k = 0; k < count; ++k) {
    const double along = 1 + k % 3;
    const int e = k < 3 ? g.Element(floor, x0 + along, y0, x0 + along, y0 + 1)
                        : g.Element(floor, x0, y0 + along, x0 + 1, y0 + along);
    g.Fail(e, t + k * dt);
  }
}

TEST(CatastrophicWave, DistantSlabsSeparatingOnSeveralFloorsAtOnceAreDetected) {
  GeneratedFrame g;
  g.Fail(g.Element(1, 4, 4, 4, 3), 0.30);  // the primary failure at A
  SeparatePanel(g, 2, 0, 1, 3, 0.32);      // panel of cell (0, 1), floor 2: 3 of 12
  SeparatePanel(g, 3, 1, 1, 4, 0.36);      // cell (1, 1), floor 3: 4 of 12
  SeparatePanel(g, 1, 1, 1, 1, 0.33);      // cell (1, 1), floor 1: 1 of 12, not separated
  const MechanismReport r = g.Detect();
  ASSERT_TRUE(r.Wave());
  const CatastrophicWave& w = *r.wave;
  EXPECT_DOUBLE_EQ(w.start, 0.32);
  EXPECT_DOUBLE_EQ(w.end, 0.36 + 3 * 0.01);
  EXPECT_EQ(w.floors, (std::vector<int>{2, 3}));
  ASSERT_EQ(w.panels.size(), 2u);
  EXPECT_EQ(w.panels[0].floor, 2);
  EXPECT_EQ(w.panels[0].cell_x, 0);
  EXPECT_EQ(w.panels[0].cell_y, 1);
  EXPECT_EQ(w.panels[0].panel, (2 - 1) * 4 + 1 * 2 + 0);  // the generator's panel id
  EXPECT_EQ(w.panels[0].failures, 3);
  EXPECT_EQ(w.panels[0].elements, 12);
  EXPECT_DOUBLE_EQ(w.panels[0].first_time, 0.32);
  EXPECT_EQ(w.panels[1].floor, 3);
  EXPECT_EQ(w.panels[1].cell_x, 1);
  EXPECT_EQ(w.panels[1].failures, 4);
  EXPECT_EQ(w.failures, 7);
  EXPECT_EQ(r.distant_separation_failures, 8);
  EXPECT_FALSE(r.primary.local);  // the wave left the adjacent cells
}

TEST(CatastrophicWave, SlowOrSingleFloorOrAdjacentOrFewSeparationsAreNot) {
  {  // the second floor separates 0.4 s later: two events, no wave
    GeneratedFrame g;
    SeparatePanel(g, 2, 0, 1, 3, 0.32);
    SeparatePanel(g, 3, 1, 1, 4, 0.72);
    const MechanismReport r = g.Detect();
    EXPECT_FALSE(r.Wave());
    EXPECT_EQ(r.distant_separation_failures, 7);
    // ... which a longer window joins.
    MechanismOptions o;
    o.wave_window = 0.5;
    EXPECT_TRUE(g.Detect(o).Wave());
  }
  {  // two distant panels, one floor
    GeneratedFrame g;
    SeparatePanel(g, 2, 0, 1, 3, 0.32);
    SeparatePanel(g, 2, 1, 1, 3, 0.33);
    EXPECT_FALSE(g.Detect().Wave());
    MechanismOptions o;
    o.wave_min_storeys = 1;
    EXPECT_TRUE(g.Detect(o).Wave());
  }
  {  // the adjacent panels on every floor: the local collapse, not a wave
    GeneratedFrame g;
    for (int floor = 1; floor <= 3; ++floor) SeparatePanel(g, floor, 0, 0, 6, 0.3);
    for (int floor = 1; floor <= 3; ++floor) SeparatePanel(g, floor, 1, 0, 6, 0.3);
    const MechanismReport r = g.Detect();
    EXPECT_FALSE(r.Wave());
    EXPECT_EQ(r.distant_separation_failures, 0);
  }
  {  // too few separations per panel (2 of 12 < 25 %)
    GeneratedFrame g;
    SeparatePanel(g, 2, 0, 1, 2, 0.32);
    SeparatePanel(g, 3, 1, 1, 2, 0.33);
    EXPECT_FALSE(g.Detect().Wave());
  }
  {  // slab elements inside distant panels (not at a beam line) do not count
    GeneratedFrame g;
    for (int floor = 2; floor <= 3; ++floor) {
      g.Fail(g.Element(floor, 1, 5, 2, 5), 0.32);
      g.Fail(g.Element(floor, 2, 5, 3, 5), 0.32);
      g.Fail(g.Element(floor, 1, 6, 2, 6), 0.32);
      g.Fail(g.Element(floor, 2, 6, 3, 6), 0.32);
    }
    const MechanismReport r = g.Detect();
    EXPECT_FALSE(r.Wave());
    EXPECT_EQ(r.distant_separation_failures, 0);
  }
}

// --- Progressive punching -------------------------------------------------------------------

// Four of the eight joints of each floor (the removed column's is left out) punched at t.
void PunchFloor(GeneratedFrame& g, int floor, double t) {
  g.Punch(floor, 0, 2, t);
  g.Punch(floor, 1, 2, t);
  g.Punch(floor, 2, 2, t + 0.01);
  g.Punch(floor, 2, 1, t + 0.02);
}

TEST(ProgressivePunching, FloorsPunchedOneAfterAnotherDownwardAreDetected) {
  GeneratedFrame g;
  PunchFloor(g, 3, 0.30);
  PunchFloor(g, 2, 0.50);
  PunchFloor(g, 1, 0.70);
  const MechanismReport r = g.Detect();
  ASSERT_TRUE(r.Punching());
  ASSERT_EQ(r.punched_floors.size(), 3u);
  const int floors[3] = {3, 2, 1};
  const double times[3] = {0.32, 0.52, 0.72};  // the fourth joint completes the half
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(r.punched_floors[k].floor, floors[k]);
    EXPECT_DOUBLE_EQ(r.punched_floors[k].time, times[k]);
    EXPECT_EQ(r.punched_floors[k].joints_punched, 4);
    EXPECT_EQ(r.punched_floors[k].joints, 8);
  }
  EXPECT_EQ(r.punching_direction, "downward");
}

TEST(ProgressivePunching, UpwardAndSimultaneousSequencesAreNamed) {
  GeneratedFrame g;
  PunchFloor(g, 1, 0.30);
  PunchFloor(g, 2, 0.50);
  EXPECT_EQ(g.Detect().punching_direction, "upward");
  PunchFloor(g, 2, 0.30);
  const MechanismReport r = g.Detect();
  EXPECT_TRUE(r.Punching());
  EXPECT_EQ(r.punching_direction, "simultaneous");
  EXPECT_EQ(r.punched_floors[0].floor, 2);  // same step: the upper first
}

TEST(ProgressivePunching, LocalCracksFewJointsOrFallingColumnsAreNot) {
  {  // the local mechanism: every beam of the removed column's bays cut at its ends
    GeneratedFrame g;
    for (int floor = 1; floor <= 3; ++floor) {
      g.Fail(g.Element(floor, 4, 4, 4, 3), 0.3);  // A
      g.Fail(g.Element(floor, 1, 0, 0, 0), 0.3);  // C
      g.Fail(g.Element(floor, 7, 0, 8, 0), 0.3);  // C
      g.Fail(g.Element(floor, 4, 0, 3, 0), 0.3);  // B
      g.Fail(g.Element(floor, 4, 0, 5, 0), 0.3);
      g.Fail(g.Element(floor, 4, 0, 4, 1), 0.3);
    }
    const MechanismReport r = g.Detect();
    EXPECT_FALSE(r.Punching());
    EXPECT_TRUE(r.punched_floors.empty());
  }
  {  // three of eight joints per floor: below half
    GeneratedFrame g;
    for (int floor = 1; floor <= 3; ++floor) {
      g.Punch(floor, 0, 2, 0.3);
      g.Punch(floor, 1, 2, 0.3);
      g.Punch(floor, 2, 2, 0.3);
    }
    EXPECT_FALSE(g.Detect().Punching());
  }
  {  // one floor only
    GeneratedFrame g;
    PunchFloor(g, 2, 0.5);
    const MechanismReport r = g.Detect();
    EXPECT_FALSE(r.Punching());
    ASSERT_EQ(r.punched_floors.size(), 1u);
    EXPECT_EQ(r.punching_direction, "");
  }
  {  // the columns had come down (joints dropped 1 m) before their arms were cut: rubble
    GeneratedFrame g;
    PunchFloor(g, 3, 0.30);
    PunchFloor(g, 2, 0.50);
    std::vector<int> joints;
    for (int floor = 2; floor <= 3; ++floor) {
      for (const auto& [i, j] : {std::pair{0, 2}, {1, 2}, {2, 2}, {2, 1}}) {
        joints.push_back(g.Node(Vec3(i * 4.0, j * 4.0, floor * 3.0)));
      }
    }
    const MechanismReport r = g.Detect({}, [&](Frame& f) {
      if (f.time > 0) {
        for (int a : joints) f.position[static_cast<std::size_t>(a)].z() -= 1.0;
      }
    });
    EXPECT_FALSE(r.Punching());
    EXPECT_TRUE(r.punched_floors.empty());
  }
}

// --- Slab tilt in free fall ----------------------------------------------------------------

// Fails every separation element of the panel of cell (cx, cy) on `floor` at t: its 3 x 3
// interior nodes become one loose piece.
void DetachPanel(GeneratedFrame& g, int floor, int cx, int cy, double t) {
  const double x0 = cx * GeneratedFrame::kL, y0 = cy * GeneratedFrame::kL, l = GeneratedFrame::kL;
  for (int a = 1; a <= 3; ++a) {
    g.Fail(g.Element(floor, x0 + a, y0, x0 + a, y0 + 1), t);
    g.Fail(g.Element(floor, x0 + a, y0 + l, x0 + a, y0 + l - 1), t);
    g.Fail(g.Element(floor, x0, y0 + a, x0 + 1, y0 + a), t);
    g.Fail(g.Element(floor, x0 + l, y0 + a, x0 + l - 1, y0 + a), t);
  }
}

// Moves the interior nodes of that panel down by `drop`, tilted by `deg` about the y axis
// through the panel's centre.
void LowerPanel(const GeneratedFrame& g, Frame& f, int floor, int cx, int cy, double drop,
                double deg) {
  const double xc = (cx + 0.5) * GeneratedFrame::kL, slope = std::tan(deg * std::numbers::pi / 180);
  for (std::size_t a = 0; a < g.run.NumNodes(); ++a) {
    const Vec3& x = g.run.initial_position[a];
    if (g.run.node_kind[a] != static_cast<int>(MemberKind::kSlab) ||
        g.run.node_storey[a] != floor || std::floor(x.x() / GeneratedFrame::kL) != cx ||
        std::floor(x.y() / GeneratedFrame::kL) != cy) {
      continue;
    }
    f.position[a].z() -= drop + slope * (x.x() - xc);
  }
}

TEST(SlabTilt, AFallingPanelsTiltIsMeasuredWhileItFalls) {
  GeneratedFrame g;
  DetachPanel(g, 2, 0, 0, 0.3);  // tilts 20 deg, then 5 deg, then lands
  DetachPanel(g, 1, 1, 0, 0.3);  // falls flat
  const MechanismReport r = g.Detect({}, [&](Frame& f) {
    if (f.time < 0.39) return;
    const bool landed = f.time > 0.7;
    LowerPanel(g, f, 2, 0, 0, landed ? 2.0 : f.time < 0.5 ? 1.0 : 1.2, f.time < 0.5 ? 20 : 5);
    LowerPanel(g, f, 1, 1, 0, landed ? 2.8 : 0.8, 0);
  });
  ASSERT_EQ(r.falling_panels.size(), 2u);
  const FallingPanel& flat = r.falling_panels[0];  // floor 1 first
  EXPECT_EQ(flat.floor, 1);
  EXPECT_EQ(flat.panel, 1);
  EXPECT_EQ(flat.cell_x, 1);
  EXPECT_NEAR(flat.tilt_deg, 0, 1e-6);
  EXPECT_FALSE(flat.tilted);
  EXPECT_EQ(flat.frames, 2);
  const FallingPanel& tilted = r.falling_panels[1];
  EXPECT_EQ(tilted.floor, 2);
  EXPECT_EQ(tilted.panel, 4);
  EXPECT_EQ(tilted.cell_x, 0);
  EXPECT_EQ(tilted.cell_y, 0);
  EXPECT_DOUBLE_EQ(tilted.first_time, 0.4);
  EXPECT_EQ(tilted.frames, 2);  // 0.4 and 0.6; landed (2 m > H / 2) at 0.8 and 1.0
  EXPECT_NEAR(tilted.tilt_deg, 20, 1e-6);
  EXPECT_DOUBLE_EQ(tilted.time, 0.4);
  EXPECT_NEAR(tilted.drop, 1.0, 1e-9);
  EXPECT_TRUE(tilted.tilted);
  EXPECT_EQ(r.tilted_panels, 1);
  EXPECT_NEAR(r.median_tilt_deg, 10, 1e-6);
}

TEST(SlabTilt, AttachedUnmovedOrLandedPanelsAreNotFalling) {
  GeneratedFrame g;
  DetachPanel(g, 2, 0, 0, 0.3);  // loose but never moves
  DetachPanel(g, 3, 0, 0, 0.3);  // loose, already 2 m down at the first frame after
  const MechanismReport r = g.Detect({}, [&](Frame& f) {
    if (f.time < 0.39) return;
    LowerPanel(g, f, 1, 0, 0, 1.0, 20);  // still attached: sags, is not falling
    LowerPanel(g, f, 3, 0, 0, 2.0, 20);
  });
  EXPECT_TRUE(r.falling_panels.empty());
  EXPECT_EQ(r.tilted_panels, 0);
  EXPECT_TRUE(std::isnan(r.median_tilt_deg));
}

// --- Drag ---------------------------------------------------------------------------------

// Floor 3's panel of cell (1, 0) breaks loose at t = 0.3; from t = 0.4 one of its spheres,
// (5, 1, 9), is down at `debris` (beside floor 2's beam y = 4 between x = 5 and 6, which fails
// at t = 0.5); `lowered` panels of floor 2 have come down 1 m by then.
MechanismReport DragScene(const Vec3& debris, const std::vector<std::pair<int, int>>& lowered,
                          int* beam = nullptr) {
  GeneratedFrame g;
  DetachPanel(g, 3, 1, 0, 0.3);
  const int e = g.Element(2, 5, 4, 6, 4);
  g.Fail(e, 0.5);
  if (beam) *beam = e;
  const int sphere = g.Node(Vec3(5, 1, 9));
  return g.Detect({}, [&](Frame& f) {
    if (f.time < 0.39) return;
    f.position[static_cast<std::size_t>(sphere)] = debris;
    for (const auto& [cx, cy] : lowered) LowerPanel(g, f, 2, cx, cy, 1.0, 0);
  });
}

TEST(Drag, FallingDebrisTouchingAFailingBeamOfAStandingPanelIsDetected) {
  int beam = -1;
  const MechanismReport r = DragScene({5.5, 3.5, 6.0}, {}, &beam);
  ASSERT_TRUE(r.Drag());
  ASSERT_EQ(r.drag.size(), 1u);
  EXPECT_EQ(r.drag[0].element, beam);
  EXPECT_EQ(r.drag[0].floor, 2);
  EXPECT_DOUBLE_EQ(r.drag[0].time, 0.5);
  EXPECT_DOUBLE_EQ(r.drag[0].frame_time, 0.4);
  EXPECT_EQ(r.drag[0].panel, (2 - 1) * 4 + 0 * 2 + 1);  // floor 2, cell (1, 0)
  EXPECT_EQ(r.drag[0].debris_fragment_nodes, 9);
  EXPECT_EQ(r.dragged_panels, 1);
  EXPECT_EQ(r.standing_perimeter_failures, 1);
  // Cell (1, 0) of floor 2 come down: the panel on the other side, (1, 1), is the standing one.
  const MechanismReport other = DragScene({5.5, 3.5, 6.0}, {{1, 0}});
  ASSERT_EQ(other.drag.size(), 1u);
  EXPECT_EQ(other.drag[0].panel, (2 - 1) * 4 + 1 * 2 + 1);
}

TEST(Drag, DebrisAwayOrNotFallingOrNoStandingPanelIsNot) {
  {  // 1.5 m away
    const MechanismReport r = DragScene({5.5, 2.5, 6.0}, {});
    EXPECT_FALSE(r.Drag());
    EXPECT_EQ(r.standing_perimeter_failures, 1);
  }
  {  // on top of the beam: landing, not a lateral impact
    const MechanismReport r = DragScene({5.5, 4.0, 6.9}, {});
    EXPECT_FALSE(r.Drag());
    EXPECT_EQ(r.standing_perimeter_failures, 1);
  }
  {  // both panels beside the beam have come down: not a standing panel's beam
    const MechanismReport r = DragScene({5.5, 3.5, 6.0}, {{1, 0}, {1, 1}});
    EXPECT_FALSE(r.Drag());
    EXPECT_EQ(r.standing_perimeter_failures, 0);
  }
  {  // a loose sphere of floor 3 touching floor 3's own beam has not fallen
    GeneratedFrame g;
    DetachPanel(g, 3, 1, 0, 0.3);
    g.Fail(g.Element(3, 5, 4, 6, 4), 0.5);
    const int sphere = g.Node(Vec3(5, 3, 9));
    const MechanismReport r = g.Detect({}, [&](Frame& f) {
      if (f.time > 0.39) f.position[static_cast<std::size_t>(sphere)] = Vec3(5.5, 3.5, 9.0);
    });
    EXPECT_FALSE(r.Drag());
    EXPECT_EQ(r.standing_perimeter_failures, 1);
  }
}

// --- Elastic wave after a hammer -------------------------------------------------------------

// The column (1, 0) of storey 2 removed; at t = 0.4 the centre node of floor 2's panel (0, 0)
// has come down onto floor 1's (2, 2, 3), which is in place: a hammer on floor 1. Floor 1's
// slab elements along y = 2 fail at the given times, at 0.5, 1.5, ..., 4.5 m from the hit.
MechanismReport HammerWave(const std::vector<double>& times, const MechanismOptions& options = {}) {
  GeneratedFrame g(2, 2, 3, 2);
  for (std::size_t k = 0; k < times.size(); ++k) {
    const double x = 2.0 + static_cast<double>(k);
    g.Fail(g.Element(1, x, 2, x + 1, 2), times[k]);
  }
  const int falling = g.Node(Vec3(2, 2, 6));
  return g.Detect(options, [&](Frame& f) {
    if (f.time > 0.39) f.position[static_cast<std::size_t>(falling)].z() = 3.0 + 0.9;
  });
}

TEST(HammerWave, FailuresSpreadingOutwardFromTheHitAreAnElasticWave) {
  const MechanismReport r = HammerWave({0.41, 0.42, 0.43, 0.45, 0.48});
  ASSERT_EQ(r.hammer.size(), 1u);
  const HammerEvent& h = r.hammer[0];
  EXPECT_EQ(h.floor_from, 2);
  EXPECT_EQ(h.floor_hit, 1);
  EXPECT_DOUBLE_EQ(h.time, 0.4);
  EXPECT_EQ(h.floor_failures_after, 5);
  EXPECT_EQ(h.hit_nodes, 1);
  EXPECT_TRUE(h.wave);
  EXPECT_NEAR(h.wave_correlation, 1.0, 1e-12);
  EXPECT_NEAR(h.wave_reach, 4.5, 1e-9);
  EXPECT_DOUBLE_EQ(h.wave_reach_time, 0.48);
}

TEST(HammerWave, InwardFewOrNearFailuresAreNot) {
  {  // the far ones first
    const HammerEvent h = HammerWave({0.48, 0.45, 0.43, 0.42, 0.41}).hammer.at(0);
    EXPECT_FALSE(h.wave);
    EXPECT_NEAR(h.wave_correlation, -1.0, 1e-12);
  }
  {  // four failures
    const HammerEvent h = HammerWave({0.41, 0.42, 0.43, 0.45}).hammer.at(0);
    EXPECT_FALSE(h.wave);
    EXPECT_NEAR(h.wave_correlation, 1.0, 1e-12);
  }
  {  // not far enough: 4.5 m < 1.2 L
    MechanismOptions o;
    o.hammer_wave_reach = 1.2;
    EXPECT_FALSE(HammerWave({0.41, 0.42, 0.43, 0.45, 0.48}, o).hammer.at(0).wave);
  }
  {  // after the window (0.2 s)
    const HammerEvent h = HammerWave({0.71, 0.72, 0.73, 0.75, 0.78}).hammer.at(0);
    EXPECT_EQ(h.floor_failures_after, 0);
    EXPECT_FALSE(h.wave);
    EXPECT_TRUE(std::isnan(h.wave_reach_time));
  }
}

// --- Options and the report -----------------------------------------------------------------

TEST(Mechanisms, OptionsOutOfRangeAreRejected) {
  std::string error;
  EXPECT_TRUE(MechanismOptions{}.IsValid(&error));
  MechanismOptions o;
  o.point_radius = 0.6;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("point radius"), std::string::npos);
  o = {};
  o.wave_panel_fraction = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o = {};
  o.wave_window = -1;
  EXPECT_FALSE(o.IsValid(&error));
  o = {};
  o.wave_min_storeys = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o = {};
  o.punch_joint_fraction = 1.5;
  EXPECT_FALSE(o.IsValid(&error));
  o = {};
  o.primary_window = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(o.IsValid(&error));
  o = {};
  o.punch_min_storeys = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o = {};
  o.hammer_wave_correlation = 2;
  EXPECT_FALSE(o.IsValid(&error));
  o = {};
  o.tilt_angle = 91;
  EXPECT_FALSE(o.IsValid(&error));
  o = {};
  o.tilt_max_drop = 0;
  EXPECT_FALSE(o.IsValid(&error));
}

// The three detectors through AnalyzeRun and the JSON report, on a run file.
TEST(Mechanisms, ReportCarriesPrimaryCollapseWaveAndPunching) {
  GeneratedFrame g;
  g.Fail(g.Element(1, 4, 4, 4, 3), 0.30);
  SeparatePanel(g, 2, 0, 1, 3, 0.32);
  SeparatePanel(g, 3, 1, 1, 4, 0.36);
  PunchFloor(g, 3, 0.50);
  PunchFloor(g, 2, 0.70);
  const rubble::test::ScopedDir dir;
  const std::string path = dir.File("run.h5");
  {
    RunWriter w(path, g.run);
    for (int k = 0; k < 6; ++k) w.Append(MakeFrame(g.run, 0.2 * k, g.failure_time));
    w.SetAttribute("removal_time", GeneratedFrame::kRemoval);
    w.Close("completed");
  }
  ASSERT_TRUE(testing::WriteFailureCause(path, g.cause));
  const AnalysisReport report = AnalyzeRun(path, {});
  std::ostringstream json;
  WriteReportJson(report, json);
  const nlohmann::json j = nlohmann::json::parse(json.str());
  const nlohmann::json& m = j["mechanisms"];
  const nlohmann::json& p = m["primary_collapse"];
  EXPECT_TRUE(p["available"].get<bool>());
  EXPECT_EQ(p["point"], "A");
  EXPECT_EQ(p["extent"], "global");
  EXPECT_DOUBLE_EQ(p["time"].get<double>(), 0.30);
  ASSERT_EQ(p["first_failures"].size(), 1u);
  EXPECT_EQ(p["first_failures"][0]["kind"], "beam");
  EXPECT_EQ(p["first_failures"][0]["storey"], 1);
  EXPECT_EQ(p["first_failures"][0]["span"], "interior");
  EXPECT_DOUBLE_EQ(p["first_failures"][0]["y"].get<double>(), 3.5);
  EXPECT_EQ(p["removed_columns"][0]["i"], 1);
  EXPECT_TRUE(m["catastrophic_wave"].get<bool>());
  EXPECT_EQ(m["catastrophic_wave_event"]["floors"], nlohmann::json({2, 3}));
  EXPECT_DOUBLE_EQ(m["catastrophic_wave_event"]["start"].get<double>(), 0.32);
  EXPECT_EQ(m["catastrophic_wave_event"]["panels"].size(), 2u);
  EXPECT_TRUE(m["progressive_punching"].get<bool>());
  EXPECT_EQ(m["punching_direction"], "downward");
  ASSERT_EQ(m["punched_floors"].size(), 2u);
  EXPECT_EQ(m["punched_floors"][0]["floor"], 3);
  EXPECT_DOUBLE_EQ(m["punched_floors"][0]["time"].get<double>(), 0.52);
  EXPECT_EQ(j["options"]["wave_window"], 0.1);
  const std::string text = FormatSummary(report);
  EXPECT_NE(text.find("primary global, started at point A"), std::string::npos) << text;
  EXPECT_NE(text.find("catastrophic wave yes"), std::string::npos) << text;
  EXPECT_NE(text.find("progressive punching yes"), std::string::npos) << text;
}

}  // namespace
}  // namespace rubble::analysis
