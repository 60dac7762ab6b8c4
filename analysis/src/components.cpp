// Connected components of the intact-element graph (see components.hpp).
#include "rubble/analysis/components.hpp"

#include <algorithm>
#include <boost/graph/compressed_sparse_row_graph.hpp>
#include <boost/graph/connected_components.hpp>
#include <cstddef>
#include <string>
#include <utility>

#include "rubble/engine/scene.hpp"

namespace rubble::analysis {

bool Components::IsStanding(int component) const {
  return std::binary_search(standing.begin(), standing.end(), component);
}

Components FindComponents(const RunStatic& run, const std::vector<double>& failure_time,
                          double time) {
  const std::size_t num_nodes = run.NumNodes();
  const std::size_t num_elements = run.connectivity.size() / 2;
  if (run.connectivity.size() % 2 != 0) {
    throw InputError("FindComponents: connectivity has an odd length " +
                     std::to_string(run.connectivity.size()));
  }
  if (failure_time.size() != num_elements) {
    throw InputError("FindComponents: failure_time has " + std::to_string(failure_time.size()) +
                     " entries for " + std::to_string(num_elements) + " elements");
  }
  if (!run.support.empty() && run.support.size() != num_nodes) {
    throw InputError("FindComponents: support has " + std::to_string(run.support.size()) +
                     " entries for " + std::to_string(num_nodes) + " nodes");
  }

  // Each intact element becomes two directed edges; the compressed sparse row graph of a
  // symmetric edge set is searched like an undirected graph by connected_components.
  std::vector<std::pair<std::size_t, std::size_t>> edges;
  edges.reserve(2 * num_elements);
  for (std::size_t e = 0; e < num_elements; ++e) {
    if (!(failure_time[e] > time)) continue;  // failed at or before `time`
    const auto a = run.connectivity[2 * e];
    const auto b = run.connectivity[2 * e + 1];
    if (a < 0 || b < 0 || static_cast<std::size_t>(a) >= num_nodes ||
        static_cast<std::size_t>(b) >= num_nodes) {
      throw InputError("FindComponents: element " + std::to_string(e) +
                       " refers to a node outside [0, " + std::to_string(num_nodes) + ")");
    }
    edges.emplace_back(a, b);
    edges.emplace_back(b, a);
  }
  using Graph = boost::compressed_sparse_row_graph<boost::directedS>;
  const Graph graph(boost::edges_are_unsorted_multi_pass, edges.begin(), edges.end(), num_nodes);

  Components result;
  result.label.assign(num_nodes, 0);
  if (num_nodes > 0) {
    result.count = static_cast<int>(boost::connected_components(
        graph, boost::make_iterator_property_map(result.label.begin(),
                                                 boost::get(boost::vertex_index, graph))));
  }
  if (!run.support.empty()) {
    std::vector<char> holds_support(static_cast<std::size_t>(result.count), 0);
    for (std::size_t i = 0; i < num_nodes; ++i) {
      if (run.support[i] != static_cast<std::int8_t>(Support::kFree)) {
        holds_support[static_cast<std::size_t>(result.label[i])] = 1;
      }
    }
    for (int c = 0; c < result.count; ++c) {
      if (holds_support[static_cast<std::size_t>(c)]) result.standing.push_back(c);
    }
  }
  return result;
}

}  // namespace rubble::analysis
