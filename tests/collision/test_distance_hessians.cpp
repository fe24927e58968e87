// Second derivatives of the distance kernels (src/collision/distance_kernels.hpp): the squared
// point-triangle and segment-segment distances' gradients and Hessians in every region, against
// central differences of the kernels' values (themselves checked against brute force in
// test_body_contact.cpp, and here once more per sample), and the distance's from them.
#include <gtest/gtest.h>

#include "collision/distance_kernels.hpp"
#include "fd_check.hpp"

#include <Eigen/Eigenvalues>

#include <map>
#include <random>

namespace taut {
namespace {

using namespace collision;

Vec3 at(const Eigen::VectorXd& v, int k) { return v.segment<3>(3 * k); }

// The region of a point-triangle configuration: the mask of its positive closest weights
// (1, 2, 4: a vertex; 3, 5, 6: an edge; 7: the face).
int pt_region(const Eigen::VectorXd& x) {
  const Vec3 w = closest_point_triangle_weights(at(x, 0), at(x, 1), at(x, 2), at(x, 3));
  return (w[0] > 0) | (w[1] > 0) << 1 | (w[2] > 0) << 2;
}
// Of an edge-edge configuration: s and t each at 0, inside, or at 1 (9 regions).
int ee_region(const Eigen::VectorXd& x) {
  const auto [s, t] = closest_segment_parameters(at(x, 0), at(x, 1), at(x, 2), at(x, 3));
  auto side = [](Real u) { return u <= 0 ? 0 : u >= 1 ? 2 : 1; };
  return 3 * side(s) + side(t);
}

// Whether every coordinate moved by +-2e-6 (twice the FD step) keeps the region: central
// differences then see one smooth branch.
bool stable(const Eigen::VectorXd& x, int (*region)(const Eigen::VectorXd&)) {
  const int r = region(x);
  for (int i = 0; i < 12; ++i)
    for (Real e : {-2e-6, 2e-6}) {
      Eigen::VectorXd y = x;
      y[i] += e;
      if (region(y) != r) return false;
    }
  return true;
}

// Brute-force distance: the closest of (N+1)(N+2)/2 barycentric samples of the triangle, or of
// N + 1 samples of p with q's closest point exact; the true distance lies in [brute - diam/N, brute].
Real brute_point_triangle(const Eigen::VectorXd& x, int N, Real& slack) {
  const Vec3 p = at(x, 0), a = at(x, 1), b = at(x, 2), c = at(x, 3);
  Real best = 1e300;
  for (int i = 0; i <= N; ++i)
    for (int j = 0; i + j <= N; ++j) {
      const Real u = Real(i) / N, v = Real(j) / N;
      best = std::min(best, (p - ((1 - u - v) * a + u * b + v * c)).norm());
    }
  slack = std::max({(a - b).norm(), (b - c).norm(), (c - a).norm()}) / N;
  return best;
}
Real brute_segments(const Eigen::VectorXd& x, int N, Real& slack) {
  const Vec3 p0 = at(x, 0), p1 = at(x, 1), q0 = at(x, 2), e = at(x, 3) - q0;
  Real best = 1e300;
  for (int i = 0; i <= N; ++i) {
    const Vec3 P = p0 + (Real(i) / N) * (p1 - p0);
    const Real t = std::clamp((P - q0).dot(e) / e.squaredNorm(), Real(0), Real(1));
    best = std::min(best, (P - (q0 + t * e)).norm());
  }
  slack = (p1 - p0).norm() / N;
  return best;
}

using Derivatives = Real (*)(const Vec3&, const Vec3&, const Vec3&, const Vec3&, Vec12*, Mat12*);

// The FD checks of one sample: d^2's gradient against FD of the kernel's value, its Hessian
// against FD of that gradient; d = sqrt(d^2)'s likewise. Tolerances: central differences with
// step 1e-6 on a C-infinity branch (stable()) at d >= 0.05 and |x| <= 2: truncation
// eps^2 |f'''| / 6 ~ 1e-12 |f'''| with |f'''| = O(1 / d^2) for the distance, round-off
// 1e-16 |f| / eps ~ 1e-10; 1e-5 relative leaves a decade above both for the near-degenerate
// samples (short edges, small angles) that the random draw yields.
void check_sample(const Eigen::VectorXd& x0, Derivatives derivatives) {
  auto d2 = [&](const Eigen::VectorXd& v) { return derivatives(at(v, 0), at(v, 1), at(v, 2), at(v, 3), nullptr, nullptr); };
  auto grad = [&](const Eigen::VectorXd& v) {
    Vec12 g;
    derivatives(at(v, 0), at(v, 1), at(v, 2), at(v, 3), &g, nullptr);
    return Eigen::VectorXd(g);
  };
  Vec12 g;
  Mat12 H;
  const Real value = derivatives(at(x0, 0), at(x0, 1), at(x0, 2), at(x0, 3), &g, &H);
  EXPECT_EQ(Eigen::VectorXd(g), grad(x0)) << "the gradient depends on whether the Hessian is asked for";
  EXPECT_LT((H - H.transpose()).norm(), 1e-12 * H.norm());
  test::expect_gradient_matches(d2, g, x0, 1e-5);
  test::expect_jacobian_matches(grad, H, x0, 1e-5);
  // The distance's derivatives from the squared distance's.
  auto dist = [&](const Eigen::VectorXd& v) { return std::sqrt(d2(v)); };
  auto dist_grad = [&](const Eigen::VectorXd& v) {
    Vec12 gv;
    const Real s = derivatives(at(v, 0), at(v, 1), at(v, 2), at(v, 3), &gv, nullptr);
    distance_from_squared(s, gv, nullptr);
    return Eigen::VectorXd(gv);
  };
  Vec12 gd = g;
  Mat12 Hd = H;
  EXPECT_DOUBLE_EQ(distance_from_squared(value, gd, &Hd), std::sqrt(value));
  test::expect_gradient_matches(dist, gd, x0, 1e-5);
  test::expect_jacobian_matches(dist_grad, Hd, x0, 1e-5);
}

TEST(DistanceHessians, PointTriangleEveryRegion) {
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<Real> u(-1, 1);
  std::map<int, int> done;  // region -> samples checked
  const int per_region = 6;
  for (int trial = 0; trial < 200000; ++trial) {
    bool all = true;
    for (int r = 1; r <= 7; ++r) all = all && done[r] >= per_region;
    if (all) break;
    Eigen::VectorXd x(12);
    for (int k = 3; k < 12; ++k) x[k] = u(rng);
    for (int k = 0; k < 3; ++k) x[k] = 2 * u(rng);
    const int r = pt_region(x);
    if (done[r] >= per_region) continue;
    const Real d = std::sqrt(point_triangle_distance2(at(x, 0), at(x, 1), at(x, 2), at(x, 3)));
    if (d < 0.05 || !stable(x, pt_region)) continue;
    Real slack;
    const Real brute = brute_point_triangle(x, 200, slack);
    EXPECT_LE(d, brute + 1e-12);
    EXPECT_GE(d, brute - slack);
    SCOPED_TRACE("region " + std::to_string(r) + ", trial " + std::to_string(trial));
    check_sample(x, point_triangle_distance2_derivatives);
    ++done[r];
  }
  for (int r = 1; r <= 7; ++r) EXPECT_EQ(done[r], per_region) << "region " << r << " not sampled";
}

TEST(DistanceHessians, SegmentSegmentEveryRegion) {
  std::mt19937_64 rng(19);
  std::uniform_real_distribution<Real> u(-1, 1);
  std::map<int, int> done;
  const int per_region = 6;
  for (int trial = 0; trial < 200000; ++trial) {
    bool all = true;
    for (int r = 0; r < 9; ++r) all = all && done[r] >= per_region;
    if (all) break;
    Eigen::VectorXd x(12);
    for (int k = 0; k < 12; ++k) x[k] = u(rng);
    const int r = ee_region(x);
    if (done[r] >= per_region) continue;
    const Vec3 d1 = at(x, 1) - at(x, 0), d2 = at(x, 3) - at(x, 2);
    const Real d = std::sqrt(segment_segment_distance2(at(x, 0), at(x, 1), at(x, 2), at(x, 3)));
    // Well away from parallel (that branch is the next test's) and from zero length.
    if (d < 0.05 || d1.norm() < 0.1 || d2.norm() < 0.1 ||
        d1.cross(d2).squaredNorm() < 1e-2 * d1.squaredNorm() * d2.squaredNorm() || !stable(x, ee_region))
      continue;
    Real slack;
    const Real brute = brute_segments(x, 2000, slack);
    EXPECT_LE(d, brute + 1e-12);
    EXPECT_GE(d, brute - slack);
    SCOPED_TRACE("region " + std::to_string(r) + ", trial " + std::to_string(trial));
    check_sample(x, segment_segment_distance2_derivatives);
    ++done[r];
  }
  for (int r = 0; r < 9; ++r) EXPECT_EQ(done[r], per_region) << "region " << r << " not sampled";
}

// Parallel and nearly parallel edges: the value and gradient stay the kernel's (Danskin's, exact
// wherever d^2 is differentiable), the Hessian is finite and symmetric, and where both
// parameters are inside it bounds the exact two-parameter Hessian from above (their difference
// is PSD: f_xx - F_t A_tt^-1 F_t^T minus the full Schur complement).
TEST(DistanceHessians, ParallelEdgesHoldOneParameter) {
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<Real> u(-1, 1);
  int bounded = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3 p0(u(rng), u(rng), u(rng)), e(u(rng), u(rng), u(rng));
    const Vec3 p1 = p0 + e;
    const Vec3 tilt = e.cross(Vec3(u(rng), u(rng), u(rng))).normalized();
    const Vec3 n = e.cross(tilt).normalized();
    // q crosses the common perpendicular through p's midpoint at its own midpoint (both
    // parameters inside) at an angle of 3e-5 (sin^2 = 9e-10 < parallel_sin2), or runs exactly
    // parallel, offset sideways (then one parameter is clamped).
    const bool exact = trial % 2;
    const Real angle = exact ? 0 : 3e-5;
    const Vec3 dir = 1.1 * (e + angle * e.norm() * tilt);
    const Vec3 q0 = p0 + 0.5 * e + (0.1 + 0.3 * std::abs(u(rng))) * n - 0.5 * dir + Vec3((exact ? 0.4 * u(rng) : 0.0) * e);
    const Vec3 q1 = q0 + dir;
    Vec12 g;
    Mat12 H;
    const Real d2 = segment_segment_distance2_derivatives(p0, p1, q0, q1, &g, &H);
    EXPECT_NEAR(d2, segment_segment_distance2(p0, p1, q0, q1), 1e-15);
    std::array<Vec3, 4> danskin;
    const Real d = segment_segment_distance_gradient(p0, p1, q0, q1, danskin);
    for (int k = 0; k < 4; ++k) EXPECT_LT((g.segment<3>(3 * k) - 2 * d * danskin[std::size_t(k)]).norm(), 1e-12);
    ASSERT_TRUE(H.allFinite());
    EXPECT_LT((H - H.transpose()).norm(), 1e-12 * H.norm());
    const auto [s, t] = closest_segment_parameters(p0, p1, q0, q1);
    if (s > 0 && s < 1 && t > 0 && t < 1) {
      const Real dc[4][2] = {{-1, 0}, {1, 0}, {0, 1}, {0, -1}};
      Mat12 exact;
      region_distance2({p0, p1, q0, q1}, edge_edge_coefficients(s, t), dc, 2, nullptr, &exact);
      const Real lowest = Eigen::SelfAdjointEigenSolver<Mat12>(H - exact).eigenvalues().minCoeff();
      EXPECT_GE(lowest, -1e-6 * exact.norm()) << "trial " << trial;
      ++bounded;
    }
  }
  EXPECT_GT(bounded, 10);
}

}  // namespace
}  // namespace taut
