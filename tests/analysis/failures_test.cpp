// Failure counts, collapse classification and the energy budget.
#include "rubble/analysis/failures.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "analysis/scenes.hpp"
#include "rubble/analysis/energy.hpp"

namespace rubble::analysis {
namespace {

using testing::SceneB;

TEST(SummariseFailures, CountsByKindStoreyAndCauseWithoutRemovedElements) {
  const SceneB scene;
  const FailureData data{scene.failure_time, scene.cause, SceneB::kRemoval};
  const FailureSummary s = SummariseFailures(scene.run, data, 1.0);
  EXPECT_EQ(s.removed, 2);
  EXPECT_EQ(s.failed, 2);
  EXPECT_EQ(s.failed_before_removal, 0);
  EXPECT_EQ(s.failed_after_removal, 2);
  EXPECT_DOUBLE_EQ(s.first_failure_after_removal, 0.2);
  EXPECT_DOUBLE_EQ(s.last_failure_after_removal, 0.6);
  ASSERT_EQ(s.counts.size(), 2u);
  // Sorted by (kind, storey, cause): beam (1) before slab (2).
  EXPECT_EQ(s.counts[0].kind, 1);
  EXPECT_EQ(s.counts[0].storey, 1);
  EXPECT_EQ(s.counts[0].cause, 1);
  EXPECT_EQ(s.counts[1].kind, 2);
  EXPECT_EQ(s.counts[1].cause, 3);
  EXPECT_EQ(s.failed_by_kind, (std::vector<int>{0, 0, 1, 1}));
  EXPECT_EQ(s.failed_by_cause[2], 1);  // tension
  EXPECT_EQ(s.failed_by_cause[4], 1);  // rotation
}

TEST(SummariseFailures, OnlyFailuresUpToTheFrameCount) {
  const SceneB scene;
  const FailureData data{scene.failure_time, scene.cause, SceneB::kRemoval};
  EXPECT_EQ(SummariseFailures(scene.run, data, 0.5).failed, 1);
  EXPECT_EQ(SummariseFailures(scene.run, data, 0.15).failed, 0);
  EXPECT_TRUE(std::isnan(SummariseFailures(scene.run, data, 0.15).first_failure_after_removal));
  EXPECT_TRUE(std::isnan(SummariseFailures(scene.run, data, 0.15).last_failure_after_removal));
  // Up to 0.5 s only the first failure counts: it is the last too.
  EXPECT_DOUBLE_EQ(SummariseFailures(scene.run, data, 0.5).last_failure_after_removal,
                   SummariseFailures(scene.run, data, 0.5).first_failure_after_removal);
}

TEST(SummariseFailures, WithoutCausesElementsFailingAtRemovalTimeAreTheRemovedOnes) {
  const SceneB scene;
  const FailureData data{scene.failure_time, {}, SceneB::kRemoval};
  const FailureSummary s = SummariseFailures(scene.run, data, 1.0);
  EXPECT_EQ(s.removed, 2);
  EXPECT_EQ(s.failed, 2);
  EXPECT_EQ(s.counts[0].cause, -1);
  EXPECT_FALSE(FailureCauseFromCode(s.counts[0].cause).has_value());
}

TEST(SummariseFailures, FailureBeforeRemovalIsAServiceFailure) {
  SceneB scene;
  scene.failure_time[scene.tie[0]] = 0.05;
  scene.cause[scene.tie[0]] = 2;
  const FailureData data{scene.failure_time, scene.cause, SceneB::kRemoval};
  const FailureSummary s = SummariseFailures(scene.run, data, 1.0);
  EXPECT_EQ(s.failed_before_removal, 1);
  const Classification c = Classify(s, 0.5, std::nullopt, std::nullopt, SceneB::kRemoval);
  ASSERT_TRUE(c.intact_under_service.has_value());
  EXPECT_FALSE(*c.intact_under_service);
}

TEST(SummariseFailures, RunWhoseColumnsWereNeverRemovedFailedBeforeTheRemoval) {
  // A service failure ends the run before the removal: removal_time is NaN in the file.
  SceneB scene;
  scene.failure_time[scene.tie[0]] = 0.05;
  scene.cause[scene.tie[0]] = 2;
  const FailureData data{scene.failure_time, scene.cause, std::nan("")};
  const FailureSummary s = SummariseFailures(scene.run, data, 1.0);
  EXPECT_GE(s.failed, 1);
  EXPECT_EQ(s.failed_before_removal, s.failed);
  EXPECT_EQ(s.failed_after_removal, 0);
  EXPECT_TRUE(std::isnan(s.first_failure_after_removal));
  EXPECT_TRUE(std::isnan(s.last_failure_after_removal));
}

TEST(Classify, ExtentFollowsDR) {
  const FailureSummary none{};
  EXPECT_EQ(Classify(none, 0.0, {}, {}, {}).extent, CollapseClass::kNone);
  EXPECT_TRUE(Classify(none, 0.0, {}, {}, {}).robust);
  EXPECT_EQ(Classify(none, 0.3, {}, {}, {}).extent, CollapseClass::kPartial);
  EXPECT_EQ(Classify(none, 1.0, {}, {}, {}).extent, CollapseClass::kTotal);
  EXPECT_EQ(Classify(none, NAN, {}, {}, {}).extent, CollapseClass::kUnknown);
  EXPECT_FALSE(Classify(none, 0.0, {}, {}, {}).intact_under_service.has_value());
}

TEST(Classify, ServiceStatusAttributeWins) {
  const FailureSummary none{};
  EXPECT_TRUE(*Classify(none, 0, std::string("intact"), {}, 0.1).intact_under_service);
  EXPECT_FALSE(*Classify(none, 0, std::string("failed"), {}, 0.1).intact_under_service);
  EXPECT_TRUE(*Classify(none, 0, std::string("plasticised"), {}, 0.1).intact_under_service);
  for (const char* unknown :
       {"not checked", "not converged", "undetermined (the run ended while equilibrating)"}) {
    const Classification c = Classify(none, 0, std::string(unknown), {}, 0.1);
    EXPECT_FALSE(c.intact_under_service.has_value()) << unknown;
    EXPECT_TRUE(c.service.has_value()) << unknown;
    EXPECT_EQ(c.service_basis.find("not recognised"), std::string::npos) << c.service_basis;
  }
  // Words the engine never writes are not guessed at (no substring matching).
  for (const char* foreign : {"whatever", "failed: 3 elements", "ok", "Intact"}) {
    const Classification c = Classify(none, 0, std::string(foreign), {}, 0.1);
    EXPECT_FALSE(c.intact_under_service.has_value()) << foreign;
    EXPECT_FALSE(c.service.has_value()) << foreign;
    EXPECT_NE(c.service_basis.find("not recognised"), std::string::npos) << c.service_basis;
  }
}

TEST(Classify, EndPhaseIsParsed) {
  const FailureSummary none{};
  const Classification rest = Classify(none, 0, {}, std::string("rest"), 0.1);
  EXPECT_EQ(rest.end, EndPhase::kRest);
  EXPECT_EQ(rest.end_phase, "rest");
  const Classification odd = Classify(none, 0, {}, std::string("settled"), 0.1);
  EXPECT_FALSE(odd.end.has_value());
  EXPECT_EQ(odd.end_phase, "settled");  // kept as written
}

TEST(EnergyBudget, ClosureErrorRelativeToTheEnergyMoved) {
  const SceneB scene;
  std::vector<double> time;
  std::vector<Energies> energies;
  for (int k = 0; k < 3; ++k) {
    const Frame f = scene.At(k);
    time.push_back(f.time);
    energies.push_back(f.energies);
  }
  const EnergyBudget b = ComputeEnergyBudget(time, energies);
  EXPECT_DOUBLE_EQ(b.scale, 25.0);
  EXPECT_DOUBLE_EQ(b.max_closure_error, 1.0);
  EXPECT_DOUBLE_EQ(b.max_relative_closure_error, 0.04);
  EXPECT_DOUBLE_EQ(b.final_relative_closure_error, 0.04);
  // The total is the last component, after every account.
  EXPECT_EQ(b.series[kEnergyFields.size()], (std::vector<double>{100, 100, 99}));
  EXPECT_STREQ(kEnergyComponentNames[kEnergyFields.size()], "total");
}

TEST(EnergyBudget, StaticRunHasZeroRelativeError) {
  const EnergyBudget b = ComputeEnergyBudget({0, 1}, {Energies{}, Energies{}});
  EXPECT_DOUBLE_EQ(b.max_relative_closure_error, 0.0);
  EXPECT_THROW(ComputeEnergyBudget({0}, {}), InputError);
}

}  // namespace
}  // namespace rubble::analysis
