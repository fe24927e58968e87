#pragma once
// The visiting loops of the position-based schedules: colour by colour over a batch stored in
// colour order (model/coloring.hpp), each colour's blocks shared among the threads of a parallel
// region or run in one serial loop, the overflow group serially; and a plain index loop.
#include "solvers/schedule/rows.hpp"

#include <omp.h>

namespace taut::schedule {

// Runs `block(begin, end)` over every colour of a batch. Parallel: called inside a parallel
// region, each colour's blocks are shared among the threads (`omp for` ends with a barrier).
// Serial: no OpenMP construct at all (small models would pay for its bookkeeping per colour).
template <bool Parallel, class Batch, class Block, class Single>
void for_each_color(const Batch& batch, bool backward, const Block& block, const Single& single) {
  const std::size_t groups = batch.color_count();
  for (std::size_t step = 0; step < groups; ++step) {
    const std::size_t c = backward ? groups - 1 - step : step;
    const Index begin = batch.color_begin[c], end = batch.color_begin[c + 1];
    if (batch.has_overflow && c + 1 == groups) {
      // Constraints that found no free colour: serial, one at a time.
      if constexpr (Parallel) {
#pragma omp single
        single(begin, end);
      } else {
        single(begin, end);
      }
      continue;
    }
    if constexpr (Parallel) {
      // Each thread takes one contiguous run of whole blocks (one call, not one per block).
      const Index blocks = (end - begin + lanes - 1) / lanes;
      const Index t = omp_get_thread_num(), threads = omp_get_num_threads();
      const Index first = begin + blocks * t / threads * lanes, last = begin + blocks * (t + 1) / threads * lanes;
      if (first < last) block(first, std::min(end, last));
#pragma omp barrier
    } else {
      block(begin, end);
    }
  }
}

// Every index in [0, n): shared among the threads (Parallel) or in one loop.
template <bool Parallel, class F>
void for_each_index(Index n, const F& f) {
  if constexpr (Parallel) {
#pragma omp for schedule(static)
    for (Index i = 0; i < n; ++i) f(i);
  } else {
    for (Index i = 0; i < n; ++i) f(i);
  }
}

}  // namespace taut::schedule
