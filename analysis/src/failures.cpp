// Failure counts and collapse classification (see failures.hpp).
#include "rubble/analysis/failures.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <tuple>

#include "rubble/engine/scene.hpp"

namespace rubble::analysis {

bool FailureData::IsRemoved(std::size_t e) const {
  if (!cause.empty()) return cause[e] == static_cast<std::int8_t>(FailureCause::kRemoved);
  return removal_time && failure_time[e] == *removal_time;
}

bool FailureData::FailedBy(std::size_t e, double t) const {
  return failure_time[e] <= t && !IsRemoved(e);
}

FailureSummary SummariseFailures(const RunStatic& run, const FailureData& data, double up_to) {
  const std::size_t num_elements = run.NumElements();
  if (data.failure_time.size() != num_elements ||
      (!data.cause.empty() && data.cause.size() != num_elements)) {
    throw InputError("failure summary: failure_time/failure_cause do not have " +
                     std::to_string(num_elements) + " entries");
  }
  const bool classified =
      run.element_kind.size() == num_elements && run.element_storey.size() == num_elements;
  FailureSummary s;
  s.up_to = up_to;
  s.elements = static_cast<int>(num_elements);
  s.first_failure_after_removal = std::numeric_limits<double>::quiet_NaN();
  s.last_failure_after_removal = std::numeric_limits<double>::quiet_NaN();
  s.failed_by_kind.assign(4, 0);
  s.failed_by_cause.assign(6, 0);
  std::map<std::tuple<int, int, int>, int> counts;
  for (std::size_t e = 0; e < num_elements; ++e) {
    const double t = data.failure_time[e];
    if (data.IsRemoved(e)) {
      ++s.removed;
      continue;
    }
    if (!(t <= up_to)) continue;
    ++s.failed;
    // A protocol run whose columns were never removed (service failure: removal_time NaN)
    // failed before the removal, all of it.
    const bool before =
        data.removal_time && (std::isnan(*data.removal_time) || t < *data.removal_time);
    if (before) {
      ++s.failed_before_removal;
    } else {
      ++s.failed_after_removal;
      if (!(s.first_failure_after_removal <= t)) s.first_failure_after_removal = t;
      if (!(s.last_failure_after_removal >= t)) s.last_failure_after_removal = t;
    }
    const int kind = classified ? std::clamp<int>(run.element_kind[e], -1, 2) : -1;
    const int storey = classified ? run.element_storey[e] : -1;
    const int cause = data.cause.empty() ? -1 : std::clamp<int>(data.cause[e], -1, 4);
    ++counts[{kind, storey, cause}];
    ++s.failed_by_kind[static_cast<std::size_t>(kind + 1)];
    ++s.failed_by_cause[static_cast<std::size_t>(cause + 1)];
  }
  for (const auto& [key, n] : counts) {
    s.counts.push_back({std::get<0>(key), std::get<1>(key), std::get<2>(key), n});
  }
  return s;
}

Classification Classify(const FailureSummary& failures, double dr,
                        const std::optional<std::string>& service_status,
                        const std::optional<std::string>& end_phase,
                        const std::optional<double>& removal_time) {
  Classification c;
  c.service_status = service_status;
  c.end_phase = end_phase;
  if (end_phase) c.end = ParseEndPhase(*end_phase);
  if (service_status) {
    c.service = ParseServiceStatus(*service_status);
    if (c.service) c.intact_under_service = CarriesServiceLoad(*c.service);
    c.service_basis = "root attribute service_status = '" + *service_status + "'";
    if (!c.service) c.service_basis += " (not recognised)";
  } else if (removal_time) {
    c.intact_under_service = failures.failed_before_removal == 0;
    c.service_basis =
        std::to_string(failures.failed_before_removal) + " element(s) failed before removal_time";
  } else {
    c.service_basis = "no service_status or removal_time in the file";
  }
  if (std::isnan(dr)) {
    c.extent = CollapseClass::kUnknown;
  } else if (dr <= 0) {
    c.extent = CollapseClass::kNone;
  } else if (dr >= 1) {
    c.extent = CollapseClass::kTotal;
  } else {
    c.extent = CollapseClass::kPartial;
  }
  c.robust = c.extent == CollapseClass::kNone && failures.failed_after_removal == 0;
  return c;
}

}  // namespace rubble::analysis
