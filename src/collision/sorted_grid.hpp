#pragma once
// Broad phase: a sorted uniform grid over axis-aligned boxes, in double precision.
//
// Why a sorted grid and not a BVH with refit: the boxes are the bodies' own primitives swept over
// a substep, rebuilt from scratch at every detection. Cloth folds and tangles, so a refitted
// hierarchy's boxes degrade (a refit keeps the rest topology of the tree while neighbours drift
// apart), while a grid's cost stays linear in the primitives. Sorting the (cell, primitive)
// entries by an exact cell key (no hash: no bucket collisions to filter) with an LSD radix sort
// is O(n), stable, and independent of the thread count, so the pairs come out in one
// deterministic order. Each pair of overlapping boxes is reported once: only in the cell that
// holds the lowest corner of the boxes' intersection (both boxes cover that cell). That is the
// cell where, on each axis, one of the two boxes starts: each entry's key carries below its
// cell the axes its box starts on there (3 bits), so a cell's entries come in 8 groups and a
// pair loop visits only the groups that together start on every axis, about 40 % of the
// cell's pairs, none of them reported in another cell. Buffers grow
// to the largest detection and are reused: no allocation once warmed up.
#include <taut/types.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace taut::collision {

struct Box {
  Vec3 lo, hi;
  bool overlaps(const Box& o) const {
    return lo[0] <= o.hi[0] && o.lo[0] <= hi[0] && lo[1] <= o.hi[1] && o.lo[1] <= hi[1] && lo[2] <= o.hi[2] &&
           o.lo[2] <= hi[2];
  }
};

/// A sort key and the index of what it sorts (the grid's cell entries, the substep's pairs).
struct KeyedIndex {
  std::uint64_t key;
  std::uint32_t index;
};

/// Stable LSD radix sort of v by the lowest key_bits bits of its keys, 11 bits a pass: O(n) and
/// independent of the thread count. scratch is reused (no allocation once it holds v's size).
inline void radix_sort(std::vector<KeyedIndex>& v, std::vector<KeyedIndex>& scratch, int key_bits) {
  constexpr int digit = 11;
  std::uint32_t count[1u << digit];
  scratch.resize(v.size());
  for (int shift = 0; shift < key_bits; shift += digit) {
    std::fill(std::begin(count), std::end(count), 0u);
    for (const KeyedIndex& e : v) ++count[(e.key >> shift) & ((1u << digit) - 1)];
    std::uint32_t sum = 0;
    for (auto& c : count) {
      const std::uint32_t k = c;
      c = sum;
      sum += k;
    }
    for (const KeyedIndex& e : v) scratch[count[(e.key >> shift) & ((1u << digit) - 1)]++] = e;
    v.swap(scratch);
  }
}

/// The same sort on `threads` threads: each pass counts the digits of contiguous chunks apart and
/// scatters chunk by chunk after the earlier chunks' elements of the same digit, so the result is
/// the serial sort's, element for element. `counts` is reused (2^11 per thread).
inline void radix_sort(std::vector<KeyedIndex>& v, std::vector<KeyedIndex>& scratch, int key_bits, int threads,
                       std::vector<std::uint32_t>& counts) {
  constexpr int digit = 11;
  constexpr std::size_t buckets = std::size_t(1) << digit;
  if (threads <= 1 || v.size() < (std::size_t(1) << 16)) {
    radix_sort(v, scratch, key_bits);
    return;
  }
  scratch.resize(v.size());
  counts.resize(buckets * std::size_t(threads));
  const std::size_t n = v.size();
  for (int shift = 0; shift < key_bits; shift += digit) {
#pragma omp parallel num_threads(threads)
    {
#ifdef _OPENMP
      const int t = omp_get_thread_num();
#else
      const int t = 0;
#endif
      const std::size_t lo = n * std::size_t(t) / std::size_t(threads), hi = n * std::size_t(t + 1) / std::size_t(threads);
      std::uint32_t* count = counts.data() + buckets * std::size_t(t);
      std::fill(count, count + buckets, 0u);
      for (std::size_t k = lo; k < hi; ++k) ++count[(v[k].key >> shift) & (buckets - 1)];
#pragma omp barrier
#pragma omp single
      {
        std::uint32_t sum = 0;  // digit by digit, chunk by chunk: the serial sort's positions
        for (std::size_t b = 0; b < buckets; ++b)
          for (int c = 0; c < threads; ++c) {
            std::uint32_t& slot = counts[buckets * std::size_t(c) + b];
            const std::uint32_t k = slot;
            slot = sum;
            sum += k;
          }
      }
      for (std::size_t k = lo; k < hi; ++k) scratch[count[(v[k].key >> shift) & (buckets - 1)]++] = v[k];
    }
    v.swap(scratch);
  }
}

class SortedGrid {
 public:
  /// Bins `boxes` into cells of edge `cell` (> 0; the caller's choice, see body_contact.cpp), on
  /// `threads` threads for many boxes (the same grid on any count).
  void build(const std::vector<Box>& boxes, Real cell, int threads = 1) {
    boxes_ = &boxes;
    entries_.clear();
    if (boxes.empty()) return;
    origin_ = boxes[0].lo;
    Vec3 top = boxes[0].hi;
    for (const Box& b : boxes) {
      origin_ = origin_.cwiseMin(b.lo);
      top = top.cwiseMax(b.hi);
    }
    // Coarsen the cell until every axis fits 20 bits (a 60-bit cell key, and the 3 bits of the
    // starts): only for scenes spanning a million cells, where more pairs per cell beats a
    // wrong key.
    inv_cell_ = 1 / cell;
    while (((top - origin_) * inv_cell_).maxCoeff() >= Real((1 << 20) - 2)) inv_cell_ *= Real(0.5);
    std::array<int, 3>& extent = extent_;
    for (int k = 0; k < 3; ++k) extent[std::size_t(k)] = cell_index(top[k], k) + 1;
    for (int k = 0; k < 3; ++k) {
      bits_[std::size_t(k)] = 1;
      while ((1 << bits_[std::size_t(k)]) < extent[std::size_t(k)]) ++bits_[std::size_t(k)];
    }
    key_bits_ = bits_[0] + bits_[1] + bits_[2] + 3;
    // Grown only when this detection needs more than the buffers hold, then with half again as
    // much headroom, so that the next detections, a little larger, allocate nothing.
    // Each box's entries start at box_first_[i] (the boxes in order: the entries one thread
    // would push), so the boxes bin on any number of threads into the same places.
    const std::size_t nb = boxes.size();
    const bool parallel = threads > 1 && nb >= 8192;
    box_first_.resize(nb + 1);
    lo_cell_.resize(nb);
    box_first_[0] = 0;
#pragma omp parallel for num_threads(threads) schedule(static) if (parallel)
    for (std::size_t i = 0; i < nb; ++i) {
      std::size_t cells = 1;
      for (int k = 0; k < 3; ++k) {
        lo_cell_[i][std::size_t(k)] = cell_index(boxes[i].lo[k], k);
        cells *= std::size_t(cell_index(boxes[i].hi[k], k) - lo_cell_[i][std::size_t(k)] + 1);
      }
      box_first_[i + 1] = cells;
    }
    for (std::size_t i = 0; i < nb; ++i) box_first_[i + 1] += box_first_[i];
    const std::size_t needed = box_first_[nb];
    if (needed > entries_.capacity()) entries_.reserve(needed + needed / 2);
    if (scratch_.capacity() < entries_.capacity()) scratch_.reserve(entries_.capacity());
    if (entry_box_.capacity() < entries_.capacity()) entry_box_.reserve(entries_.capacity());
    entries_.resize(needed);
#pragma omp parallel for num_threads(threads) schedule(static) if (parallel)
    for (std::size_t i = 0; i < nb; ++i) {
      const Box& b = boxes[i];
      const int* lo = lo_cell_[i].data();
      int hi[3];
      for (int k = 0; k < 3; ++k) hi[k] = cell_index(b.hi[k], k);
      std::size_t e = box_first_[i];
      for (int z = lo[2]; z <= hi[2]; ++z)
        for (int y = lo[1]; y <= hi[1]; ++y)
          for (int x = lo[0]; x <= hi[0]; ++x) {
            const std::uint64_t starts = std::uint64_t(x == lo[0]) | std::uint64_t(y == lo[1]) << 1 |
                                         std::uint64_t(z == lo[2]) << 2;
            entries_[e++] = {key(x, y, z) << 3 | starts, std::uint32_t(i)};
          }
    }
    radix_sort(entries_, scratch_, key_bits_, parallel ? threads : 1, radix_counts_);
    // Each entry's box in float, in the entries' (cell) order: a pair loop reads its cell's boxes
    // in sequence, half the bytes. Rounding to nearest is monotone, so a <= b implies
    // float(a) <= float(b): boxes that overlap in double overlap in float, and the float test
    // only drops pairs the double test (run after it) would drop.
    entry_box_.resize(entries_.size());
    const std::size_t ne = entries_.size();
#pragma omp parallel for num_threads(threads) schedule(static) if (parallel)
    for (std::size_t e = 0; e < ne; ++e) {
      const Box& b = boxes[entries_[e].index];
      entry_box_[e] = {float(b.lo[0]), float(b.lo[1]), float(b.lo[2]), float(b.hi[0]), float(b.hi[1]), float(b.hi[2])};
    }
  }

  /// Calls f(i, j) (i < j) once for every pair of overlapping boxes with accept(i, j) true
  /// (accept sees each candidate once per shared cell: keep it cheap), in the grid's order.
  template <class Accept, class F>
  void for_each_pair(const Accept& accept, const F& f) const {
    const std::vector<Box>& boxes = *boxes_;
    const std::size_t n = entries_.size();
    for (std::size_t begin = 0; begin < n;) {
      std::size_t end = begin + 1;
      while (end < n && entries_[end].key >> 3 == entries_[begin].key >> 3) ++end;
      for (std::size_t a = begin; a < end; ++a)
        for (std::size_t b = a + 1; b < end; ++b) {
          if (((entries_[a].key | entries_[b].key) & 7) != 7) continue;  // the lowest corner is elsewhere
          std::uint32_t i = entries_[a].index, j = entries_[b].index;
          if (i > j) std::swap(i, j);
          if (!accept(i, j) || !boxes[i].overlaps(boxes[j])) continue;
          f(i, j);
        }
      begin = end;
    }
  }

  /// The same for the pairs with one box in [a_lo, a_hi) and the other in [b_lo, b_hi) (the same
  /// range: the pairs within it). A cell's entries are in box order, so each range is one
  /// stretch of the cell's run and no other pair is looked at.
  template <bool exact = true, class F>
  void for_each_pair_between(std::uint32_t a_lo, std::uint32_t a_hi, std::uint32_t b_lo, std::uint32_t b_hi,
                             const F& f) const {
    for_each_pair_between<exact>(a_lo, a_hi, b_lo, b_hi, f, 0, entries_.size());
  }

  /// The same over the cells whose entries start in [first_entry, last_entry) (cell_start gives
  /// such bounds): parts of the grid for threads, their pairs in the grid's order part by part.
  /// With exact false, the pairs whose boxes overlap in float (rounded to nearest): a superset
  /// of the pairs overlapping in double, for a caller whose own test on the pair implies the
  /// double overlap (it then reads the boxes once).
  template <bool exact = true, class F>
  void for_each_pair_between(std::uint32_t a_lo, std::uint32_t a_hi, std::uint32_t b_lo, std::uint32_t b_hi,
                             const F& f, std::size_t first_entry, std::size_t last_entry) const {
    const std::vector<Box>& boxes = *boxes_;
    const std::size_t n = entries_.size();
    const bool same = a_lo == b_lo && a_hi == b_hi;
    for (std::size_t begin = first_entry; begin < last_entry;) {
      const std::uint64_t cell = entries_[begin].key >> 3;
      // The cell's 8 groups by the axes their boxes start on here (group g: [first[g], first[g + 1])).
      std::size_t first[9];
      std::size_t e = begin;
      for (std::uint64_t g = 0; g < 8; ++g) {
        first[g] = e;
        while (e < n && entries_[e].key == (cell << 3 | g)) ++e;
      }
      first[8] = e;
      const std::size_t end = e;
      // Within a group the entries are in box order: a range is one stretch of it.
      auto stretch = [&](std::size_t g, std::uint32_t lo, std::uint32_t hi, std::size_t& s0, std::size_t& s1) {
        s0 = first[g];
        while (s0 < first[g + 1] && entries_[s0].index < lo) ++s0;
        s1 = s0;
        while (s1 < first[g + 1] && entries_[s1].index < hi) ++s1;
      };
      for (std::size_t ga = 0; ga < 8; ++ga) {
        if (first[ga] == first[ga + 1]) continue;
        std::size_t a0, a1;
        stretch(ga, a_lo, a_hi, a0, a1);
        if (a0 == a1) continue;
        // Partners start on the axes this group does not (the same range: each group pair once).
        for (std::size_t gb = same ? ga : 0; gb < 8; ++gb) {
          if ((ga | gb) != 7 || first[gb] == first[gb + 1]) continue;
          std::size_t b0, b1;
          stretch(gb, b_lo, b_hi, b0, b1);
          for (std::size_t a = a0; a < a1; ++a) {
            const FloatBox& fa = entry_box_[a];
            // The overlapping entries gathered without a branch, 64 at a time (whether a box
            // overlaps is hard to predict), then reported in order.
            std::uint32_t hit[64];
            for (std::size_t b = same && gb == ga ? a + 1 : b0; b < b1;) {
              const std::size_t stop = std::min(b1, b + 64);
              int hits = 0;
              for (; b < stop; ++b) {
                hit[hits] = std::uint32_t(b);
                hits += fa.overlaps(entry_box_[b]);
              }
              for (int h = 0; h < hits; ++h) {
                std::uint32_t i = entries_[a].index, j = entries_[hit[h]].index;
                if (same && i > j) std::swap(i, j);
                if (exact && !boxes[i].overlaps(boxes[j])) continue;
                f(i, j);
              }
            }
          }
        }
      }
      begin = end;
    }
  }

  /// Calls f(k) once for every box k whose box overlaps `query` (a box that was not binned, e.g.
  /// one primitive's box after the build): a binary search for each cell the query covers, and
  /// each box reported only in the cell of the lowest corner of its intersection with the query.
  template <class F>
  void for_each_overlapping(const Box& query, const F& f) const {
    const std::vector<Box>& boxes = *boxes_;
    if (entries_.empty()) return;
    int lo[3], hi[3];
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(cell_index(query.lo[k], k), extent_[std::size_t(k)] - 1);
      hi[k] = std::min(cell_index(query.hi[k], k), extent_[std::size_t(k)] - 1);
    }
    for (int z = lo[2]; z <= hi[2]; ++z)
      for (int y = lo[1]; y <= hi[1]; ++y)
        for (int x = lo[0]; x <= hi[0]; ++x) {
          const std::uint64_t cell = key(x, y, z);
          auto it = std::lower_bound(entries_.begin(), entries_.end(), cell << 3,
                                     [](const Entry& e, std::uint64_t c) { return e.key < c; });
          for (; it != entries_.end() && it->key >> 3 == cell; ++it) {
            const std::uint32_t k = it->index;
            if (!boxes[k].overlaps(query)) continue;
            const auto& c = lo_cell_[k];
            if (key(std::max(c[0], lo[0]), std::max(c[1], lo[1]), std::max(c[2], lo[2])) != cell) continue;
            f(k);
          }
        }
  }

  std::size_t entry_count() const { return entries_.size(); }

  /// The first entry of the cell that holds entry e, or the end: where a part of the entries
  /// (for_each_pair_between's range) may start.
  std::size_t cell_start(std::size_t e) const {
    if (e >= entries_.size()) return entries_.size();
    while (e > 0 && entries_[e - 1].key >> 3 == entries_[e].key >> 3) --e;
    return e;
  }

 private:
  using Entry = KeyedIndex;  // (cell key, box)
  struct FloatBox {
    float lo[3], hi[3];
    bool overlaps(const FloatBox& o) const {
      // (& not &&: no branch per axis; most pairs of a cell fail on some axis)
      return (lo[0] <= o.hi[0]) & (o.lo[0] <= hi[0]) & (lo[1] <= o.hi[1]) & (o.lo[1] <= hi[1]) & (lo[2] <= o.hi[2]) &
             (o.lo[2] <= hi[2]);
    }
  };
  int cell_index(Real v, int axis) const {
    const Real c = std::floor((v - origin_[axis]) * inv_cell_);
    return int(std::clamp(c, Real(0), Real((1 << 20) - 1)));
  }
  std::uint64_t key(int x, int y, int z) const {
    return std::uint64_t(x) | (std::uint64_t(y) << bits_[0]) | (std::uint64_t(z) << (bits_[0] + bits_[1]));
  }
  const std::vector<Box>* boxes_ = nullptr;
  Vec3 origin_ = Vec3::Zero();
  Real inv_cell_ = 1;
  std::array<int, 3> bits_{}, extent_{};
  int key_bits_ = 0;
  std::vector<Entry> entries_, scratch_;
  std::vector<FloatBox> entry_box_;  // (entries) each entry's box in float, rounded to nearest
  std::vector<std::array<int, 3>> lo_cell_;  // (boxes) each box's lowest cell, per axis
  std::vector<std::size_t> box_first_;       // (boxes + 1) where each box's entries start, unsorted
  std::vector<std::uint32_t> radix_counts_;  // the threaded sort's digit counts
};

}  // namespace taut::collision
