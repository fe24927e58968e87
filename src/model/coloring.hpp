#pragma once
// Graph colouring of a constraint batch: no two constraints of one colour share a particle, so a
// colour's projections are independent (Fratarcangeli et al. 2016). Done once at model build;
// batches are stored colour by colour, so a sweep walks contiguous ranges.
#include <taut/types.hpp>

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

namespace taut {

/// Greedy first-fit colouring with at most 64 colours (a bitset per particle); constraints that
/// find no free colour go to a last, serial overflow group. Returns the permutation (new order ->
/// old index) and fills `color_begin` (colours + 1 offsets; the overflow group, possibly empty, is
/// the last range, flagged by `has_overflow`).
template <std::size_t K>
std::vector<Index> color_constraints(const std::vector<std::array<Index, K>>& particles,
                                     std::size_t particle_count, std::vector<Index>& color_begin,
                                     bool& has_overflow) {
  constexpr int max_colors = 64;
  std::vector<std::uint64_t> used(particle_count, 0);
  std::vector<int> color(particles.size());
  int colors = 0;
  has_overflow = false;
  for (std::size_t j = 0; j < particles.size(); ++j) {
    std::uint64_t mask = 0;
    for (Index i : particles[j]) mask |= used[i];
    if (mask == ~std::uint64_t(0)) {
      color[j] = max_colors;  // overflow
      has_overflow = true;
      continue;
    }
    const int c = __builtin_ctzll(~mask);
    color[j] = c;
    colors = std::max(colors, c + 1);
    for (Index i : particles[j]) used[i] |= std::uint64_t(1) << c;
  }
  const int groups = colors + (has_overflow ? 1 : 0);
  std::vector<Index> count(groups + 1, 0);
  for (int c : color) ++count[(c == max_colors ? colors : c) + 1];
  for (int g = 0; g < groups; ++g) count[g + 1] += count[g];
  color_begin = count;
  std::vector<Index> order(particles.size());
  std::vector<Index> next(count.begin(), count.end() - 1);
  for (std::size_t j = 0; j < particles.size(); ++j) order[next[color[j] == max_colors ? colors : color[j]]++] = Index(j);
  // Inside a colour, by lowest particle index: the order cannot change a colour's result, but
  // it keeps a block's particles close in memory, and a thread's share of every colour (a
  // contiguous range) on the same part of the mesh, so rows stay in that core's cache. (In
  // construction order a colour could list all horizontal edges, then all vertical ones: each
  // thread then touched the whole mesh, and 2 threads ran a sweep 1.0-1.5x as fast as one.)
  // The overflow group is serial, so its order stays.
  std::vector<Index> lowest(particles.size());
  for (std::size_t j = 0; j < particles.size(); ++j)
    lowest[j] = *std::min_element(particles[j].begin(), particles[j].end());
  for (int c = 0; c < colors; ++c)
    std::stable_sort(order.begin() + count[c], order.begin() + count[c + 1],
                     [&](Index a, Index b) { return lowest[a] < lowest[b]; });
  return order;
}

/// Reorders a per-constraint array by `order` (new position -> old index).
template <class T>
void permute(std::vector<T>& values, const std::vector<Index>& order) {
  std::vector<T> out;
  out.reserve(order.size());
  for (Index j : order) out.push_back(values[j]);
  values.swap(out);
}

}  // namespace taut
