#pragma once
// Anderson acceleration of a fixed-point iteration z <- T(z) (Anderson 1965; "type II" as in
// Walker & Ni 2011, eq. 2.1; Peng et al. 2018 use it on projective dynamics). With the last m
// residuals f_k = T(z_k) - z_k and images T(z_k), the next iterate is
//   z_(k+1) = T(z_k) - sum_i gamma_i (T(z_(k-i+1)) - T(z_(k-i))),
//   gamma = argmin |f_k - sum_i gamma_i (f_(k-i+1) - f_(k-i))|_W,
// the combination of recent images whose linearised residual is smallest. On a linear map it
// is GMRES-like (Walker & Ni, Theorem 2.2); at a fixed point f = 0 and nothing changes, so the
// answer is T's. Safeguard: a residual that grows more than twofold over one iteration restarts
// the history, and the plain image T(z_k) is kept (restarted Anderson, Walker & Ni sec. 4; a
// residual test in place of Peng et al.'s energy test, which XPBD's map has no energy for).
// Everything is sized in prepare(): mix() allocates nothing. The dot products run serially in
// index order, so the result is the same for any thread count.
#include <taut/types.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <cstddef>
#include <vector>

namespace taut {

class AndersonAcceleration {
 public:
  static constexpr int max_history = 16;

  /// History m in [0, max_history] (0: off) over vectors of weight.size() entries; the norm is
  /// |f|_W^2 = sum_k weight_k f_k^2. Reuses its storage when the sizes are unchanged.
  void prepare(int history, const std::vector<Real>& weight) {
    history_ = std::clamp(history, 0, max_history);
    const std::size_t dim = weight.size();
    if (weight_.size() != dim || d_residual_.size() != dim * std::size_t(history_)) {
      weight_ = weight;
      residual_.assign(dim, 0);
      previous_residual_.assign(dim, 0);
      previous_image_.assign(dim, 0);
      d_residual_.assign(dim * std::size_t(history_), 0);
      d_image_.assign(dim * std::size_t(history_), 0);
    } else {
      std::copy(weight.begin(), weight.end(), weight_.begin());
    }
    restart();
  }

  bool enabled() const { return history_ > 0; }

  /// Forget the history (a new fixed-point problem: the next step).
  void restart() {
    count_ = -1;
    head_ = 0;
    previous_norm2_ = 0;
  }

  /// z: the iterate the map was applied to; image: T(z), replaced by the accelerated iterate.
  /// Returns whether it changed image (false: first call, restart, or no history).
  bool mix(const std::vector<Real>& z, std::vector<Real>& image) {
    if (history_ == 0) return false;
    const std::size_t dim = weight_.size();
    Real norm2 = 0;
    for (std::size_t k = 0; k < dim; ++k) {
      residual_[k] = image[k] - z[k];
      norm2 += weight_[k] * residual_[k] * residual_[k];
    }
    if (count_ >= 0) {
      Real* dr = d_residual_.data() + std::size_t(head_) * dim;
      Real* di = d_image_.data() + std::size_t(head_) * dim;
      for (std::size_t k = 0; k < dim; ++k) {
        dr[k] = residual_[k] - previous_residual_[k];
        di[k] = image[k] - previous_image_[k];
      }
      head_ = (head_ + 1) % history_;
      count_ = std::min(count_ + 1, history_);
    } else {
      count_ = 0;
    }
    const bool grew = previous_norm2_ > 0 && norm2 > 4 * previous_norm2_;
    std::copy(residual_.begin(), residual_.end(), previous_residual_.begin());
    std::copy(image.begin(), image.end(), previous_image_.begin());
    previous_norm2_ = norm2;
    if (grew) {
      count_ = 0;
      head_ = 0;
      return false;
    }
    const int m = count_;
    if (m == 0) return false;
    // The m x m normal equations of the least-squares problem, on the stack (max_history).
    using Small = Eigen::Matrix<Real, Eigen::Dynamic, Eigen::Dynamic, 0, max_history, max_history>;
    using SmallVec = Eigen::Matrix<Real, Eigen::Dynamic, 1, 0, max_history, 1>;
    Small A(m, m);
    SmallVec b(m);
    for (int i = 0; i < m; ++i) {
      const Real* ri = d_residual_.data() + std::size_t(i) * dim;
      Real bi = 0;
      for (std::size_t k = 0; k < dim; ++k) bi += weight_[k] * ri[k] * residual_[k];
      b[i] = bi;
      for (int j = 0; j <= i; ++j) {
        const Real* rj = d_residual_.data() + std::size_t(j) * dim;
        Real a = 0;
        for (std::size_t k = 0; k < dim; ++k) a += weight_[k] * ri[k] * rj[k];
        A(i, j) = A(j, i) = a;
      }
    }
    // Tikhonov term: near-collinear differences (a converged history) stay solvable.
    const Real trace = A.trace();
    if (!(trace > 0)) return false;
    A.diagonal().array() += 1e-12 * trace / Real(m);
    const SmallVec gamma = A.ldlt().solve(b);
    if (!gamma.allFinite()) return false;
    for (int i = 0; i < m; ++i) {
      const Real* di = d_image_.data() + std::size_t(i) * dim;
      for (std::size_t k = 0; k < dim; ++k) image[k] -= gamma[i] * di[k];
    }
    return true;
  }

 private:
  int history_ = 0, count_ = -1, head_ = 0;
  Real previous_norm2_ = 0;
  std::vector<Real> weight_, residual_, previous_residual_, previous_image_;
  std::vector<Real> d_residual_, d_image_;  // history_ columns of dim, a ring from head_
};

}  // namespace taut
