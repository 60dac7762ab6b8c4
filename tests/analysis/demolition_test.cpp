// Demolition ratio on hand-made panel states (scene B, see scenes.hpp).
#include "rubble/analysis/demolition.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "analysis/scenes.hpp"

namespace rubble::analysis {
namespace {

using testing::SceneB;

DemolitionState Evaluate(const SceneB& scene, const Frame& frame, DemolitionOptions options = {}) {
  DemolitionCalculator calc(scene.run, options);
  DemolitionState state;
  calc.Evaluate(FindComponents(scene.run, frame.failure_time, frame.time), frame.position, state);
  return state;
}

TEST(Demolition, PanelsAndDefaultThresholdOfSceneB) {
  const SceneB scene;
  DemolitionCalculator calc(scene.run, {});
  ASSERT_TRUE(calc.Available());
  EXPECT_EQ(calc.PanelIds().size(), 4u);
  EXPECT_EQ(calc.Storeys(), (std::vector<std::int32_t>{1, 2}));
  EXPECT_EQ(calc.PanelsPerStorey(), (std::vector<int>{2, 2}));
  EXPECT_DOUBLE_EQ(calc.DropThreshold(), 0.5);  // H / 6 with H = 3 m
  EXPECT_DOUBLE_EQ(calc.PanelArea(), 16.0);
}

TEST(Demolition, IntactStructureHasZeroDR) {
  const SceneB scene;
  const DemolitionState s = Evaluate(scene, scene.At(0));
  EXPECT_EQ(s.lost_panels, 0);
  EXPECT_DOUBLE_EQ(s.total, 0.0);
}

TEST(Demolition, DetachedPanelIsLostBeforeItMoves) {
  const SceneB scene;
  const DemolitionState s = Evaluate(scene, scene.At(1));
  EXPECT_DOUBLE_EQ(s.total, 0.25);
  EXPECT_EQ(s.panel_lost, (std::vector<char>{0, 1, 0, 0}));
  EXPECT_EQ(s.per_storey, (std::vector<double>{0.5, 0.0}));
}

// Scene B as an irregular frame: bays of 4 and 6 m, so panel 1 (and 3) has area 24 m^2 and DR
// weighs the panels by area; the default drop threshold is the lowest storey's sixth.
TEST(Demolition, IrregularFrameWeighsPanelsByArea) {
  SceneB scene;
  scene.run.frame.bays_x = {4.0, 6.0};
  scene.run.frame.bays_y = {4.0};
  scene.run.frame.storey_heights = {3.0, 3.0};
  DemolitionCalculator calc(scene.run, {});
  EXPECT_TRUE(std::isnan(calc.PanelArea()));
  EXPECT_EQ(calc.PanelAreas(), (std::vector<double>{16.0, 24.0, 16.0, 24.0}));
  const DemolitionState s = Evaluate(scene, scene.At(1));
  EXPECT_EQ(s.panel_lost, (std::vector<char>{0, 1, 0, 0}));
  EXPECT_DOUBLE_EQ(s.total, 24.0 / 80.0);
  EXPECT_EQ(s.per_storey, (std::vector<double>{24.0 / 40.0, 0.0}));
  EXPECT_DOUBLE_EQ(s.lost_area, 24.0);
  scene.run.frame.storey_heights = {3.0, 2.4};
  EXPECT_DOUBLE_EQ(DemolitionCalculator(scene.run, {}).DropThreshold(), 0.4);
  // The regular scene's lost area: the lost panels times L^2.
  EXPECT_DOUBLE_EQ(Evaluate(SceneB(), scene.At(1)).lost_area, 16.0);
}

TEST(Demolition, DroppedPanelIsLostAndHalfDroppedIsNot) {
  const SceneB scene;
  const DemolitionState s = Evaluate(scene, scene.At(2));
  EXPECT_EQ(s.panel_lost, (std::vector<char>{0, 1, 1, 0}));  // panel 3: 2 of 4, no majority
  EXPECT_DOUBLE_EQ(s.total, 0.5);
  EXPECT_EQ(s.per_storey, (std::vector<double>{0.5, 0.5}));
  EXPECT_EQ(s.lost_per_storey, (std::vector<int>{1, 1}));
}

TEST(Demolition, ThresholdAndLostFractionAreParameters) {
  const SceneB scene;
  DemolitionOptions options;
  options.lost_fraction = 0.4;  // 2 of 4 now suffices
  EXPECT_DOUBLE_EQ(Evaluate(scene, scene.At(2), options).total, 0.75);
  options = {};
  options.drop_threshold = 1.5;  // the 1 m drops no longer count
  EXPECT_DOUBLE_EQ(Evaluate(scene, scene.At(2), options).total, 0.25);
}

TEST(Demolition, TotalCollapseWhenEverythingDetaches) {
  const SceneB scene;
  Frame frame = scene.At(2);
  for (double& t : frame.failure_time) t = std::min(t, 0.9);  // every element failed
  EXPECT_DOUBLE_EQ(Evaluate(scene, frame).total, 1.0);
}

TEST(Demolition, RunWithoutPanelsIsNotAvailable) {
  const testing::SceneA scene;
  DemolitionCalculator calc(scene.run, {});
  EXPECT_FALSE(calc.Available());
  EXPECT_DOUBLE_EQ(calc.DropThreshold(), kDefaultDropThreshold);
}

TEST(Demolition, InvalidOptionsThrow) {
  const SceneB scene;
  DemolitionOptions options;
  options.drop_threshold = -1;
  EXPECT_THROW(DemolitionCalculator(scene.run, options), InputError);
  options = {};
  options.lost_fraction = 1.0;
  EXPECT_THROW(DemolitionCalculator(scene.run, options), InputError);
}

}  // namespace
}  // namespace rubble::analysis
