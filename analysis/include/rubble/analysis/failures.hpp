// Element failures and the collapse classification of a run (docs/analysis.md,
// "Classification"): the paper's outcomes of Sec. "Phase diagram of final states".
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "rubble/engine/outcomes.hpp"
#include "rubble/engine/run_file.hpp"

namespace rubble::analysis {

// The `/elements/failure_cause` codes are rubble::FailureCause, the kinds rubble::MemberKind
// (rubble/engine/outcomes.hpp).

// What the run file says about failures, besides failure_time.
struct FailureData {
  std::vector<double> failure_time;    // [E], +inf while intact
  std::vector<std::int8_t> cause;      // [E] or empty when the file has no causes
  std::optional<double> removal_time;  // root attribute `removal_time`
  // True when element e was deleted by the protocol: cause 4, or, without causes, failing
  // exactly at removal_time.
  bool IsRemoved(std::size_t e) const;
  // True when element e had failed by time t and was not removed.
  bool FailedBy(std::size_t e, double t) const;
};

struct FailureCount {
  int kind = -1;    // MemberKind code (MemberKindFromCode)
  int storey = -1;  // element_storey (-1 without classification)
  int cause = -1;   // FailureCause code (FailureCauseFromCode), -1 without causes
  int count = 0;
};

struct FailureSummary {
  double up_to = 0;  // failures counted with failure_time <= up_to [s]
  int elements = 0;
  int removed = 0;                         // deleted by the protocol (any time)
  int failed = 0;                          // failed by up_to, removed ones excluded
  int failed_before_removal = 0;           // failure_time < removal_time (service-load failures)
  int failed_after_removal = 0;            // removal_time <= failure_time <= up_to (all failures
                                           // when the run has no removal_time)
  double first_failure_after_removal = 0;  // NaN when none
  double last_failure_after_removal = 0;   // when the failures stopped; NaN when none
  std::vector<FailureCount> counts;        // by (kind, storey, cause), sorted, failed ones only
  std::vector<int> failed_by_kind;         // index kind + 1 (none, column, beam, slab)
  std::vector<int> failed_by_cause;        // index cause + 1 (unknown, intact, tension, ...)

  // The counts by name (0 when the summary has none of that kind or cause).
  int Failed(MemberKind kind) const { return At(failed_by_kind, static_cast<int>(kind) + 1); }
  int Failed(FailureCause cause) const { return At(failed_by_cause, static_cast<int>(cause) + 1); }

 private:
  static int At(const std::vector<int>& v, int i) {
    return i >= 0 && i < static_cast<int>(v.size()) ? v[static_cast<std::size_t>(i)] : 0;
  }
};

// Throws InputError when failure_time or cause do not have one entry per element.
FailureSummary SummariseFailures(const RunStatic& run, const FailureData& data, double up_to);

struct Classification {
  // Whether the intact structure carried the service load: the root attribute
  // `service_status` when present (CarriesServiceLoad: intact, plasticised -> yes; failed ->
  // no; e.g. "not checked" or a word the engine never writes -> unknown), otherwise "no
  // element failed before removal_time" when the run has a removal_time, otherwise unknown.
  std::optional<bool> intact_under_service;
  std::string service_basis;  // how intact_under_service was decided, in words
  std::optional<std::string> service_status, end_phase;  // raw attributes when present
  // The attributes parsed; std::nullopt when absent or not a word the engine writes.
  std::optional<ServiceStatus> service;
  std::optional<EndPhase> end;
  CollapseClass extent = CollapseClass::kUnknown;  // DR = 0, 0 < DR < 1, DR = 1
  bool robust = false;                             // extent none and no failure after the removal
};

// `dr` is the demolition ratio (NaN when unavailable: extent unknown).
Classification Classify(const FailureSummary& failures, double dr,
                        const std::optional<std::string>& service_status,
                        const std::optional<std::string>& end_phase,
                        const std::optional<double>& removal_time);

}  // namespace rubble::analysis
