// Adding the plastic law's per-element datasets to a run file, for tests and post-processing
// tools (docs/hdf5-schema.md; the engine writes its own, and the renderer reads them with
// rubble::RunReader):
//   /elements/failure_cause [E]   int8: 0 intact, 1 tension, 2 compression, 3 rotation,
//                                       4 removed by the protocol
//   /elements/damage        [F,E] f64: failure-criterion value in [0, 1]
//   /elements/plastic       [F,E] f64: accumulated plastic measure
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rubble/engine/outcomes.hpp"  // FailureCause: the failure_cause codes

namespace rubble::render {

// Writes (creates or replaces) one of the optional datasets in an existing run file, through
// the engine (rubble::AddElementSeries, rubble::AddFailureCause: the layout RunWriter gives
// them, f64 for damage/plastic). `values` is frames x elements (row-major) for
// damage/plastic, with the file's frame and element counts; elements for failure_cause.
// Throws InputError.
void WriteElementField(const std::string& run_path, const std::string& name,
                       const std::vector<float>& values, std::int64_t frames,
                       std::int64_t elements);
void WriteFailureCause(const std::string& run_path, const std::vector<std::int8_t>& cause);

}  // namespace rubble::render
