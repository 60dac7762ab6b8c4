// Run-file content the analysis needs beyond the static part and the frames: the optional
// attributes and the final failure causes, read through rubble::RunReader.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "rubble/engine/run_file.hpp"

namespace rubble::analysis {

// Optional datasets and attributes (absent in files of runs that predate them).
struct RunExtras {
  std::vector<std::int8_t> failure_cause;     // /elements/failure_cause [E]; empty if absent
  std::optional<double> removal_time;         // root attribute `removal_time` [s]
  std::optional<std::string> end_phase;       // root attribute `end_phase`
  std::optional<std::string> service_status;  // root attribute `service_status`
};

// Reads the optional content of reader's file (RunReader has checked the shape of
// /elements/failure_cause when it opened the file). Throws InputError (one line naming the
// file and the dataset) when it cannot be read. Numeric `end_phase` / `service_status`
// attributes are returned as their decimal text.
RunExtras ReadRunExtras(const RunReader& reader);

}  // namespace rubble::analysis
