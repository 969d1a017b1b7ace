#pragma once
// The clusters whose drain must start anew (lazy draining, docs/theory.md §4.2): their rate, entry
// pore or life changed since the last jump. Marked by the clusters and the interface, read by
// the drainage.
#include <cstdint>
#include <vector>

namespace poredry::drying {

struct DrainMarks {
  bool lazy = false;                  // off: nothing is marked
  bool all = true;                    // the rates were swept: every cluster drains anew
  std::vector<std::int64_t> marked;   // clusters whose rate, entry pore or life changed
  std::vector<std::uint8_t> is_marked;
  // `ids`: cluster ids in use, so that the flags keep up with new clusters
  void mark(std::int64_t c, std::size_t ids) {
    if (!lazy) return;
    if (static_cast<std::size_t>(c) >= is_marked.size()) is_marked.resize(ids + 1024, 0);
    if (!is_marked[c]) {
      is_marked[c] = 1;
      marked.push_back(c);
    }
  }
  void clear() {
    for (std::int64_t c : marked) is_marked[c] = 0;
    marked.clear();
  }
};

}  // namespace poredry::drying
