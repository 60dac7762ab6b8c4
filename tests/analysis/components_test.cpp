// FindComponents on small graphs whose components are known by construction.
#include "rubble/analysis/components.hpp"

#include <gtest/gtest.h>

#include <set>
#include <vector>

#include "rubble/engine/scene.hpp"

namespace rubble::analysis {
namespace {

RunStatic MakeGraph(int num_nodes, const std::vector<std::int32_t>& connectivity) {
  RunStatic run;
  run.mass.assign(num_nodes, 1.0);
  run.radius.assign(num_nodes, 0.1);
  run.support.assign(num_nodes, static_cast<std::int8_t>(Support::kFree));
  run.initial_position.assign(num_nodes, Vec3::Zero());
  run.connectivity = connectivity;
  run.rest_length.assign(connectivity.size() / 2, 1.0);
  return run;
}

TEST(FindComponents, ChainSplitsWhereElementsFailed) {
  // 0-1-2-3-4-5, element 2 (2-3) fails at t = 1.
  RunStatic run = MakeGraph(6, {0, 1, 1, 2, 2, 3, 3, 4, 4, 5});
  std::vector<double> failure(5, kInf);
  failure[2] = 1.0;
  const Components before = FindComponents(run, failure, 0.5);
  EXPECT_EQ(before.count, 1);
  const Components at = FindComponents(run, failure, 1.0);  // intact iff failure_time > t
  EXPECT_EQ(at.count, 2);
  EXPECT_EQ(at.label[0], at.label[2]);
  EXPECT_EQ(at.label[3], at.label[5]);
  EXPECT_NE(at.label[2], at.label[3]);
}

TEST(FindComponents, IsolatedNodesAreTheirOwnComponents) {
  RunStatic run = MakeGraph(4, {});
  const Components c = FindComponents(run, {}, 0.0);
  EXPECT_EQ(c.count, 4);
  std::set<int> labels(c.label.begin(), c.label.end());
  EXPECT_EQ(labels.size(), 4u);
  EXPECT_TRUE(c.standing.empty());
}

TEST(FindComponents, StandingComponentsHoldSupports) {
  // Two triangles {0,1,2}, {3,4,5} and a pair {6,7}; node 0 clamped, node 7 pinned.
  RunStatic run = MakeGraph(8, {0, 1, 1, 2, 2, 0, 3, 4, 4, 5, 5, 3, 6, 7});
  run.support[0] = static_cast<std::int8_t>(Support::kClamped);
  run.support[7] = static_cast<std::int8_t>(Support::kPinned);
  const Components c = FindComponents(run, std::vector<double>(7, kInf), 0.0);
  ASSERT_EQ(c.count, 3);
  EXPECT_EQ(c.standing.size(), 2u);
  EXPECT_TRUE(c.IsStanding(c.label[1]));
  EXPECT_TRUE(c.IsStanding(c.label[6]));
  EXPECT_FALSE(c.IsStanding(c.label[4]));
  for (int label : c.label) {
    EXPECT_GE(label, 0);
    EXPECT_LT(label, c.count);
  }
}

TEST(FindComponents, GridCutInHalfByFailedColumnOfEdges) {
  // n x n grid; fail every horizontal edge between columns k-1 and k.
  constexpr int kN = 30, kCut = 12;
  std::vector<std::int32_t> conn;
  std::vector<double> failure;
  auto id = [](int i, int j) { return i * kN + j; };
  for (int i = 0; i < kN; ++i) {
    for (int j = 0; j < kN; ++j) {
      if (j + 1 < kN) {
        conn.insert(conn.end(), {id(i, j), id(i, j + 1)});
        failure.push_back(j + 1 == kCut ? 0.0 : kInf);
      }
      if (i + 1 < kN) {
        conn.insert(conn.end(), {id(i, j), id(i + 1, j)});
        failure.push_back(kInf);
      }
    }
  }
  RunStatic run = MakeGraph(kN * kN, conn);
  const Components c = FindComponents(run, failure, 0.0);
  EXPECT_EQ(c.count, 2);
  EXPECT_EQ(c.label[id(0, 0)], c.label[id(kN - 1, kCut - 1)]);
  EXPECT_NE(c.label[id(0, 0)], c.label[id(0, kCut)]);
}

TEST(FindComponents, MismatchedFailureTimesThrow) {
  RunStatic run = MakeGraph(3, {0, 1, 1, 2});
  EXPECT_THROW(FindComponents(run, {kInf}, 0.0), InputError);
}

}  // namespace
}  // namespace rubble::analysis
