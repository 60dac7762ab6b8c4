// One pass over every frame of a run: DR(t) and the mechanism detectors.
//
// Reads only the positions of each frame (RunReader::ReadPositions); failure times are the final
// ones, read once. The components are recomputed only when an element fails between two frames, so
// a pass costs about one decompressed position chunk per frame plus O(slab nodes).
#pragma once

#include <cstdint>
#include <vector>

#include "rubble/analysis/demolition.hpp"
#include "rubble/analysis/mechanisms.hpp"
#include "rubble/engine/run_file.hpp"

namespace rubble::analysis {

struct DemolitionHistory {
  std::vector<double> time;                     // [s], every frame
  std::vector<double> total;                    // DR(t); empty without panels
  std::vector<std::int32_t> storeys;            // floor levels, as DemolitionCalculator::Storeys
  std::vector<std::vector<double>> per_storey;  // [storey index][frame]
  int component_updates = 0;                    // frames at which components were recomputed
};

// Visits frames [0, NumFrames()). `demolition` and `mechanisms` may be null (skipped);
// failure_time is the run's [E] final failure times (Frame::failure_time of any frame).
DemolitionHistory ScanFrames(const RunReader& reader, const std::vector<double>& failure_time,
                             DemolitionCalculator* demolition, MechanismDetector* mechanisms);

}  // namespace rubble::analysis
