#include "poredry/graph.hpp"

namespace poredry::graph {

PoreGraph::PoreGraph(const Network& net) {
  const std::size_t np = net.n_pores();
  start.assign(np + 1, 0);
  for (std::size_t t = 0; t < net.n_throats(); ++t)
    if (net.throat_open(t)) ++start[net.throat_conns[t][0] + 1], ++start[net.throat_conns[t][1] + 1];
  for (std::size_t p = 0; p < np; ++p) start[p + 1] += start[p];
  adj.resize(start[np]);
  throat.resize(start[np]);
  std::vector<std::int64_t> at(start.begin(), start.end() - 1);
  for (std::size_t t = 0; t < net.n_throats(); ++t)
    if (net.throat_open(t)) {
      const auto [a, b] = net.throat_conns[t];
      adj[at[a]] = b, throat[at[a]++] = t;
      adj[at[b]] = a, throat[at[b]++] = t;
    }
}

std::vector<std::int64_t> components(const PoreGraph& g, const std::vector<std::uint8_t>& member, std::int64_t& count) {
  const std::size_t n = member.size();
  std::vector<std::int64_t> label(n, -1);
  count = 0;
  std::vector<std::int64_t> stack;
  for (std::size_t s = 0; s < n; ++s) {
    if (!member[s] || label[s] >= 0) continue;
    label[s] = count;
    stack.assign(1, static_cast<std::int64_t>(s));
    while (!stack.empty()) {
      const std::int64_t x = stack.back();
      stack.pop_back();
      for (std::int64_t e = g.start[x]; e < g.start[x + 1]; ++e)
        if (member[g.adj[e]] && label[g.adj[e]] < 0) {
          label[g.adj[e]] = count;
          stack.push_back(g.adj[e]);
        }
    }
    ++count;
  }
  return label;
}

}  // namespace poredry::graph
