// The outcome enums (outcomes.hpp): the words are those of docs/hdf5-schema.md, and Parse is
// the inverse of ToString.
#include "rubble/engine/outcomes.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace rubble {
namespace {

template <typename E, typename ParseFn>
void ExpectWords(const std::vector<std::pair<E, std::string>>& words, ParseFn parse) {
  for (const auto& [value, word] : words) {
    EXPECT_EQ(ToString(value), word);
    const std::optional<E> back = parse(word);
    ASSERT_TRUE(back.has_value()) << word;
    EXPECT_EQ(*back, value) << word;
  }
  EXPECT_FALSE(parse("no such word").has_value());
}

TEST(Outcomes, RunStatusWordsAreTheSchemas) {
  ExpectWords<RunStatus>({{RunStatus::kRunning, "running"},
                          {RunStatus::kCompleted, "completed"},
                          {RunStatus::kInterrupted, "interrupted"},
                          {RunStatus::kFailed, "failed"}},
                         ParseRunStatus);
  EXPECT_EQ(ParseRunStatus("failed: write error: disk full"), RunStatus::kFailed);
  EXPECT_FALSE(ParseRunStatus("failed:").has_value());
  EXPECT_FALSE(ParseRunStatus("Completed").has_value());
  EXPECT_FALSE(ParseRunStatus("").has_value());
}

TEST(Outcomes, EndPhaseWordsAreTheSchemas) {
  ExpectWords<EndPhase>({{EndPhase::kTEnd, "t_end"},
                         {EndPhase::kRest, "rest"},
                         {EndPhase::kQuiet, "quiet"},
                         {EndPhase::kEquilibrium, "equilibrium"},
                         {EndPhase::kFailure, "failure"},
                         {EndPhase::kServiceFailure, "service-failure"},
                         {EndPhase::kNoEquilibrium, "no-equilibrium"},
                         {EndPhase::kYield, "yield"},
                         {EndPhase::kBlowUp, "blow-up"},
                         {EndPhase::kInterrupted, "interrupted"},
                         {EndPhase::kWriteError, "write-error"}},
                        ParseEndPhase);
  EXPECT_FALSE(ParseEndPhase("settled").has_value());
  EXPECT_FALSE(ParseEndPhase("Rest").has_value());
}

TEST(Outcomes, ServiceStatusWordsAreTheSchemas) {
  ExpectWords<ServiceStatus>(
      {{ServiceStatus::kNone, ""},
       {ServiceStatus::kIntact, "intact"},
       {ServiceStatus::kPlasticised, "plasticised"},
       {ServiceStatus::kFailed, "failed"},
       {ServiceStatus::kNotConverged, "not converged"},
       {ServiceStatus::kNotChecked, "not checked"},
       {ServiceStatus::kUndetermined, "undetermined (the run ended while equilibrating)"}},
      ParseServiceStatus);
  EXPECT_EQ(CarriesServiceLoad(ServiceStatus::kIntact), true);
  EXPECT_EQ(CarriesServiceLoad(ServiceStatus::kPlasticised), true);
  EXPECT_EQ(CarriesServiceLoad(ServiceStatus::kFailed), false);
  EXPECT_FALSE(CarriesServiceLoad(ServiceStatus::kNotConverged).has_value());
  EXPECT_FALSE(CarriesServiceLoad(ServiceStatus::kNotChecked).has_value());
}

TEST(Outcomes, CollapseFailureMemberAndStabilityWords) {
  ExpectWords<CollapseClass>({{CollapseClass::kUnknown, "unknown"},
                              {CollapseClass::kNone, "none"},
                              {CollapseClass::kPartial, "partial"},
                              {CollapseClass::kTotal, "total"}},
                             ParseCollapseClass);
  ExpectWords<FailureCause>({{FailureCause::kIntact, "intact"},
                             {FailureCause::kTension, "tension"},
                             {FailureCause::kCompression, "compression"},
                             {FailureCause::kRotation, "rotation"},
                             {FailureCause::kRemoved, "removed"}},
                            ParseFailureCause);
  ExpectWords<MemberKind>({{MemberKind::kNone, "none"},
                           {MemberKind::kColumn, "column"},
                           {MemberKind::kBeam, "beam"},
                           {MemberKind::kSlab, "slab"}},
                          ParseMemberKind);
  ExpectWords<StabilityMode>({{StabilityMode::kNone, "none"},
                              {StabilityMode::kTranslational, "translational"},
                              {StabilityMode::kRotational, "rotational"},
                              {StabilityMode::kContact, "contact"},
                              {StabilityMode::kContactDamping, "contact damping"},
                              {StabilityMode::kGlobalDamping, "global damping"}},
                             ParseStabilityMode);
}

TEST(Outcomes, RunFileCodes) {
  // /elements/failure_cause: 0 intact .. 4 removed; element_kind: -1 none .. 2 slab.
  for (int code = 0; code <= 4; ++code) {
    ASSERT_TRUE(FailureCauseFromCode(code).has_value());
    EXPECT_EQ(static_cast<int>(*FailureCauseFromCode(code)), code);
  }
  EXPECT_FALSE(FailureCauseFromCode(-1).has_value());
  EXPECT_FALSE(FailureCauseFromCode(5).has_value());
  for (int code = -1; code <= 2; ++code) {
    ASSERT_TRUE(MemberKindFromCode(code).has_value());
    EXPECT_EQ(static_cast<int>(*MemberKindFromCode(code)), code);
  }
  EXPECT_FALSE(MemberKindFromCode(-2).has_value());
  EXPECT_FALSE(MemberKindFromCode(3).has_value());
}

}  // namespace
}  // namespace rubble
