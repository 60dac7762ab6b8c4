// The frame-by-frame pass (see history.hpp).
#include "rubble/analysis/history.hpp"

#include <algorithm>
#include <cmath>

#include "rubble/engine/scene.hpp"

namespace rubble::analysis {

DemolitionHistory ScanFrames(const RunReader& reader, const std::vector<double>& failure_time,
                             DemolitionCalculator* demolition, MechanismDetector* mechanisms) {
  const RunStatic& run = reader.Static();
  if (failure_time.size() != run.NumElements()) {
    throw InputError(reader.path() + ": failure_time does not have " +
                     std::to_string(run.NumElements()) + " entries");
  }
  DemolitionHistory history;
  history.time = reader.Times();
  const std::size_t frames = history.time.size();
  const bool with_dr = demolition != nullptr && demolition->Available();
  if (with_dr) {
    history.storeys = demolition->Storeys();
    history.total.reserve(frames);
    history.per_storey.assign(history.storeys.size(), {});
    for (auto& s : history.per_storey) s.reserve(frames);
  }
  if (frames == 0 || (!with_dr && mechanisms == nullptr)) return history;

  // Components change only when the number of failure times <= t changes.
  std::vector<double> sorted_failures;
  for (double t : failure_time) {
    if (std::isfinite(t)) sorted_failures.push_back(t);
  }
  std::sort(sorted_failures.begin(), sorted_failures.end());

  std::vector<Vec3> position;
  Components components;
  std::ptrdiff_t failed_count = -1;
  DemolitionState state;
  for (std::size_t k = 0; k < frames; ++k) {
    const double t = history.time[k];
    const auto failed = std::upper_bound(sorted_failures.begin(), sorted_failures.end(), t) -
                        sorted_failures.begin();
    if (failed != failed_count) {
      components = FindComponents(run, failure_time, t);
      failed_count = failed;
      ++history.component_updates;
    }
    reader.ReadPositions(static_cast<std::int64_t>(k), position);
    if (with_dr) {
      demolition->Evaluate(components, position, state);
      history.total.push_back(state.total);
      for (std::size_t s = 0; s < state.per_storey.size(); ++s) {
        history.per_storey[s].push_back(state.per_storey[s]);
      }
    }
    if (mechanisms != nullptr) {
      const double next = k + 1 < frames ? history.time[k + 1] : kInf;
      mechanisms->Observe(t, next, components, position);
    }
  }
  return history;
}

}  // namespace rubble::analysis
