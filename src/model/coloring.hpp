#pragma once
// Graph colouring of a constraint batch: no two constraints of one colour share a particle, so a
// colour's projections are independent (Fratarcangeli et al. 2016). Done once at model build;
// batches are stored colour by colour, so a sweep walks contiguous ranges.
#include <taut/types.hpp>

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
