#pragma once
// The pore graph shared by the drying and the liquid transfer of a rebuilt network: the pores
// linked through their open throats (Network::throat_open, docs/theory.md §2.3) as compressed rows,
// union-find, and the connected components of a set of pores.
#include <cstdint>
#include <numeric>
#include <utility>
#include <vector>

#include "poredry/network.hpp"

namespace poredry::graph {

// The open throats of every pore as compressed rows: the links of pore p are
// [start[p], start[p + 1]), each with its neighbour, its throat and the throat's entry
// pressure. A pore lists its throats in increasing throat index.
struct PoreGraph {
  std::vector<std::int64_t> start, adj;
  std::vector<std::size_t> throat;
  explicit PoreGraph(const Network& net);
  std::int64_t n_pores() const { return static_cast<std::int64_t>(start.size()) - 1; }
  std::int64_t n_links() const { return start.back(); }
};

// Disjoint sets with path halving; unite(a, b) makes b's root the root of both.
class UnionFind {
 public:
  explicit UnionFind(std::size_t n = 0) : parent_(n) { std::iota(parent_.begin(), parent_.end(), std::size_t{0}); }
  void reset(std::size_t n) {
    parent_.resize(n);
    std::iota(parent_.begin(), parent_.end(), std::size_t{0});
  }
  std::size_t find(std::size_t a) {
    while (parent_[a] != a) a = parent_[a] = parent_[parent_[a]];
    return a;
  }
  void unite(std::size_t a, std::size_t b) { parent_[find(a)] = find(b); }
  // a becomes a root's child under b (a must be a root): the caller chose which root stays
  void attach(std::size_t a, std::size_t b) { parent_[a] = b; }
  std::size_t size() const { return parent_.size(); }

 private:
  std::vector<std::size_t> parent_;
};

// Connected components of the pores with member[p] != 0 through the graph's links, numbered
// from 0 in the order of their lowest pore; -1 for the others. `count` gets their number.
std::vector<std::int64_t> components(const PoreGraph& g, const std::vector<std::uint8_t>& member, std::int64_t& count);

}  // namespace poredry::graph
