// Node -> element adjacency of two-node elements (CSR), the one builder for the model's force
// gather, the contacts' exclusion rule (bonded pairs) and the renderer's per-node values of
// element quantities.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace rubble {

// The elements at each node, in element order (so gathers over them are deterministic).
// Entries are element << 1 | end, end 0 for the element's first node and 1 for its second.
struct NodeElementAdjacency {
  std::vector<std::int32_t> offset;  // [N + 1]: node i's entries are [offset[i], offset[i + 1])
  std::vector<std::int32_t> entry;   // [2 E]
  static std::int32_t Element(std::int32_t entry) { return entry >> 1; }
  static int End(std::int32_t entry) { return entry & 1; }
};

// node_of(e, end) returns the node index (in [0, num_nodes)) of element e's end 0 or 1.
template <class NodeOf>
NodeElementAdjacency BuildNodeElementAdjacency(std::size_t num_nodes, std::size_t num_elements,
                                               NodeOf node_of) {
  NodeElementAdjacency a;
  a.offset.assign(num_nodes + 1, 0);
  for (std::size_t e = 0; e < num_elements; ++e) {
    ++a.offset[static_cast<std::size_t>(node_of(e, 0)) + 1];
    ++a.offset[static_cast<std::size_t>(node_of(e, 1)) + 1];
  }
  for (std::size_t i = 0; i < num_nodes; ++i) a.offset[i + 1] += a.offset[i];
  a.entry.resize(static_cast<std::size_t>(a.offset[num_nodes]));
  std::vector<std::int32_t> fill(a.offset.begin(), a.offset.end() - 1);
  for (std::size_t e = 0; e < num_elements; ++e) {
    for (int end = 0; end < 2; ++end) {
      a.entry[static_cast<std::size_t>(fill[static_cast<std::size_t>(node_of(e, end))]++)] =
          static_cast<std::int32_t>((e << 1) | static_cast<std::size_t>(end));
    }
  }
  return a;
}

}  // namespace rubble
