// Fragments of hand-made scenes: masses, centroids, ground contact, M_1 / M_F.
#include "rubble/analysis/fragments.hpp"

#include <gtest/gtest.h>

#include <limits>

#include "analysis/scenes.hpp"

namespace rubble::analysis {
namespace {

using testing::SceneA;
constexpr double kTol = 1e-12;

TEST(FindFragments, MassesCentroidsAndRestingOfSceneA) {
  const SceneA scene;
  const Frame frame = scene.Final();
  const Components c = FindComponents(scene.run, frame.failure_time, frame.time);
  const FragmentSet set = FindFragments(scene.run.mass, scene.run.radius, c, frame.position,
                                        frame.velocity, FragmentOptions{});
  ASSERT_EQ(set.fragments.size(), 4u);
  EXPECT_NEAR(set.total_mass, 35, kTol);
  EXPECT_NEAR(set.standing_mass, 20, kTol);
  EXPECT_EQ(set.standing_node_count, 2);
  EXPECT_NEAR(set.fragment_mass, 15, kTol);
  EXPECT_NEAR(set.single_sphere_mass, 9, kTol);
  EXPECT_NEAR(set.SingleSphereShare(), 0.6, kTol);

  const Fragment& triangle = set.fragments[0];
  EXPECT_EQ(triangle.node_count, 3);
  EXPECT_NEAR(triangle.mass, 6, kTol);
  EXPECT_NEAR(triangle.centroid.x(), 6.7 / 6, kTol);
  EXPECT_NEAR(triangle.centroid.y(), 0.1, kTol);
  EXPECT_NEAR(triangle.centroid.z(), 0.1, kTol);
  EXPECT_TRUE(triangle.Resting());

  // The two 4 kg spheres: the grounded one first (smaller component id), then the falling one.
  EXPECT_NEAR(set.fragments[1].mass, 4, kTol);
  EXPECT_TRUE(set.fragments[1].Resting());
  EXPECT_NEAR(set.fragments[2].mass, 4, kTol);
  EXPECT_FALSE(set.fragments[2].touches_ground);
  EXPECT_FALSE(set.fragments[2].at_rest);
  EXPECT_NEAR(set.fragments[2].rms_speed, 3, kTol);
  EXPECT_NEAR(set.fragments[3].mass, 1, kTol);
  EXPECT_TRUE(set.fragments[3].at_rest);
  EXPECT_FALSE(set.fragments[3].touches_ground);  // in the air, not moving

  EXPECT_EQ(set.fragment_of_node[0], -1);
  EXPECT_EQ(set.fragment_of_node[3], 0);
  EXPECT_EQ(set.fragment_of_node[7], 3);
  const std::vector<double> x = set.NormalisedMasses();
  EXPECT_NEAR(x[0], 6.0 / 35, kTol);
}

TEST(FindFragments, BeforeTheFailureTheTwoSpheresAreOneFragment) {
  const SceneA scene;
  const Frame frame = testing::MakeFrame(scene.run, 0.25, scene.failure_time);
  const Components c = FindComponents(scene.run, frame.failure_time, frame.time);
  const FragmentSet set = FindFragments(scene.run.mass, scene.run.radius, c, frame.position,
                                        frame.velocity, FragmentOptions{});
  ASSERT_EQ(set.fragments.size(), 3u);
  EXPECT_NEAR(set.fragments[0].mass, 8, kTol);
  EXPECT_EQ(set.fragments[0].node_count, 2);
  EXPECT_NEAR(set.single_sphere_mass, 1, kTol);
}

TEST(FindFragments, GroundToleranceIsAFractionOfTheRadius) {
  const SceneA scene;
  Frame frame = scene.Final();
  frame.position[5].z() = 0.1 + 0.011;  // gap 0.011 m = 0.11 r
  const Components c = FindComponents(scene.run, frame.failure_time, frame.time);
  FragmentOptions options;
  const FragmentSet strict =
      FindFragments(scene.run.mass, scene.run.radius, c, frame.position, frame.velocity, options);
  EXPECT_FALSE(strict.fragments[1].touches_ground);
  options.ground_tolerance = 0.2;
  const FragmentSet loose =
      FindFragments(scene.run.mass, scene.run.radius, c, frame.position, frame.velocity, options);
  EXPECT_TRUE(loose.fragments[1].touches_ground);
}

TEST(FindFragments, ExcludedNodesCountInNoMass) {
  const SceneA scene;
  const Frame frame = scene.Final();
  const Components c = FindComponents(scene.run, frame.failure_time, frame.time);
  std::vector<char> excluded(scene.run.NumNodes(), 0);
  excluded[7] = 1;
  const FragmentSet set = FindFragments(scene.run.mass, scene.run.radius, c, frame.position,
                                        frame.velocity, FragmentOptions{}, excluded);
  EXPECT_EQ(set.fragments.size(), 3u);
  EXPECT_NEAR(set.total_mass, 34, kTol);
  EXPECT_EQ(set.excluded_node_count, 1);
  EXPECT_EQ(set.fragment_of_node[7], -1);
}

TEST(FindFragments, InvalidOptionsThrow) {
  const SceneA scene;
  const Frame frame = scene.Final();
  const Components c = FindComponents(scene.run, frame.failure_time, frame.time);
  FragmentOptions options;
  options.rest_speed = -1;
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("rest_speed"), std::string::npos);
  EXPECT_THROW(
      FindFragments(scene.run.mass, scene.run.radius, c, frame.position, frame.velocity, options),
      InputError);
}

}  // namespace
}  // namespace rubble::analysis

namespace rubble::analysis {
namespace {

TEST(FindFragments, NonFinitePositionsNeitherCrashNorTouchTheGround) {
  const testing::SceneA scene;
  Frame frame = scene.Final();
  frame.position[7] = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());
  const Components c = FindComponents(scene.run, frame.failure_time, frame.time);
  const FragmentSet set = FindFragments(scene.run.mass, scene.run.radius, c, frame.position,
                                        frame.velocity, FragmentOptions{});
  ASSERT_EQ(set.fragments.size(), 4u);
  EXPECT_EQ(set.fragments[3].lowest_node, 7);
  EXPECT_FALSE(set.fragments[3].touches_ground);
}

}  // namespace
}  // namespace rubble::analysis
