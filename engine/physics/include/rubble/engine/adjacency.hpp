// Node -> element adjacency of two-node elements (CSR), the one builder for the model's force
// gather, the contacts' exclusion rule (bonded pairs) and the renderer's per-node values of
// element quantities; and its general form, items grouped by node (the model's external loads).
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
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

// Items grouped by node (CSR): node i's items are entry[offset[i] .. offset[i + 1]), each an
// item index, in item order. node_of(k) gives item k's node (in [0, num_nodes)).
struct NodeItems {
  std::vector<std::int32_t> offset;  // [N + 1]
  std::vector<std::int32_t> entry;   // [num_items]
};
template <class NodeOf>
NodeItems BuildNodeItems(std::size_t num_nodes, std::size_t num_items, NodeOf node_of) {
  NodeItems a;
  a.offset.assign(num_nodes + 1, 0);
  for (std::size_t k = 0; k < num_items; ++k) ++a.offset[static_cast<std::size_t>(node_of(k)) + 1];
  for (std::size_t i = 0; i < num_nodes; ++i) a.offset[i + 1] += a.offset[i];
  a.entry.resize(num_items);
  std::vector<std::int32_t> fill(a.offset.begin(), a.offset.end() - 1);
  for (std::size_t k = 0; k < num_items; ++k) {
    a.entry[static_cast<std::size_t>(fill[static_cast<std::size_t>(node_of(k))]++)] =
        static_cast<std::int32_t>(k);
  }
  return a;
}

// node_of(e, end) returns the node index (in [0, num_nodes)) of element e's end 0 or 1. The
// element ends are the items 2 e + end, so an entry is element << 1 | end.
template <class NodeOf>
NodeElementAdjacency BuildNodeElementAdjacency(std::size_t num_nodes, std::size_t num_elements,
                                               NodeOf node_of) {
  NodeItems items = BuildNodeItems(num_nodes, 2 * num_elements, [&](std::size_t k) {
    return node_of(k >> 1, static_cast<int>(k & 1));
  });
  return {std::move(items.offset), std::move(items.entry)};
}

}  // namespace rubble
