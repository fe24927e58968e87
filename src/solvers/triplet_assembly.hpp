#pragma once
// A sparse matrix refilled from triplets in one pass. A Newton or SQP iteration emits its
// Hessian's triplets in the same (row, column) sequence while the pattern holds (elements in
// table order, each contact pair's 16 blocks zeros included: IncrementalPotential's
// pattern_revision), so each triplet's slot in the compressed matrix is found once, after a
// setFromTriplets, and later fills write the values straight there: the first triplet of a
// slot sets it and the others add in triplet order, as setFromTriplets sums duplicates (Eigen
// 3.4: insertion order, then collapseDuplicates), so the matrix has the same bits. Where the
// sequence differs (a new pattern, a contact list of another length) it falls back to
// setFromTriplets and finds the slots again. setFromTriplets sorts and transposes the whole list
// on every call; on a contact scene it was a quarter of newton's time (docs/benchmarks.md).
#include <taut/types.hpp>

#include <Eigen/Sparse>

#include <algorithm>
#include <cstdint>
#include <vector>

namespace taut {

class TripletAssembly {
 public:
  void assemble(const std::vector<Eigen::Triplet<Real>>& t, Eigen::SparseMatrix<Real>& m) {
    if (m.isCompressed() && m.rows() == rows_ && m.cols() == cols_ && m.nonZeros() == nonzeros_ &&
        t.size() == slot_.size() && m.valuePtr() == values_) {
      // One pass: refill, and check that the sequence is the one the slots were found for (on
      // a difference the fill is thrown away below).
      Real* v = m.valuePtr();
      std::uint64_t differs = 0;
      for (std::size_t k = 0; k < t.size(); ++k) {
        const Eigen::Triplet<Real>& e = t[k];
        differs |= key(e.row(), e.col()) ^ key_[k];
        const std::uint32_t s = slot_[k] & ~first_bit;
        v[s] = (slot_[k] & first_bit) ? e.value() : v[s] + e.value();
      }
      if (differs == 0) return;
    }
    m.setFromTriplets(t.begin(), t.end());
    rows_ = m.rows();
    cols_ = m.cols();
    nonzeros_ = m.nonZeros();
    values_ = m.valuePtr();
    key_.resize(t.size());
    slot_.resize(t.size());
    seen_.assign(std::size_t(nonzeros_), 0);
    const int* outer = m.outerIndexPtr();
    const int* inner = m.innerIndexPtr();
    for (std::size_t k = 0; k < t.size(); ++k) {
      const int row = t[k].row(), col = t[k].col();
      key_[k] = key(row, col);
      const std::uint32_t s = std::uint32_t(std::lower_bound(inner + outer[col], inner + outer[col + 1], row) - inner);
      slot_[k] = s | (seen_[s] ? 0 : first_bit);
      seen_[s] = 1;
    }
  }

 private:
  static constexpr std::uint32_t first_bit = 1u << 31;  // in slot_: the slot's first triplet
  static std::uint64_t key(int row, int col) { return (std::uint64_t(std::uint32_t(row)) << 32) | std::uint32_t(col); }
  Eigen::Index rows_ = -1, cols_ = -1, nonzeros_ = -1;
  const Real* values_ = nullptr;  // the matrix the slots point into
  std::vector<std::uint64_t> key_;  // (triplets) row and column
  std::vector<std::uint32_t> slot_;  // (triplets) index into the values, first_bit on a slot's first
  std::vector<char> seen_;
};

}  // namespace taut
