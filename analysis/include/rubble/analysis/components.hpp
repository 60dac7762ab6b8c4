// Connected components of the element graph at one instant (Boost.Graph).
#pragma once

#include <vector>

#include "rubble/engine/run_file.hpp"

namespace rubble::analysis {

struct Components {
  std::vector<int> label;     // per node: component id in [0, count)
  int count = 0;
  std::vector<int> standing;  // ids of components that hold a clamped or pinned support
  bool IsStanding(int component) const;
};

// Vertices are nodes; edges are elements intact at `time` (failure_time[e] > time).
Components FindComponents(const RunStatic& run, const std::vector<double>& failure_time,
                          double time);

}  // namespace rubble::analysis
