// Base-cutting and hammer detectors on hand-made frames.
#include "rubble/analysis/mechanisms.hpp"

#include <gtest/gtest.h>

#include <limits>

#include "analysis/test_runs.hpp"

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
