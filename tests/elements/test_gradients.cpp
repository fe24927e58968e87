// Finite-difference checks of every constraint gradient, and of the energies the solvers read.
#include "elements/bending.hpp"
#include "elements/distance.hpp"
#include "elements/pin.hpp"
#include "fd_check.hpp"

#include <cmath>
#include <cstdio>
#include <random>

using namespace taut;
using elements::Bending;
using elements::Distance;
using elements::Pin;

namespace {

Eigen::VectorXd random_points(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::VectorXd x(3 * n);
  for (int i = 0; i < 3 * n; ++i) x[i] = g(rng);
  return x;
}

Vec3 at(const Eigen::VectorXd& x, int i) { return x.segment<3>(3 * i); }

}  // namespace

TEST(Gradients, Distance) {
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const Eigen::VectorXd x = random_points(2, seed);
    const double rest = 0.7;
    auto f = [&](const Eigen::VectorXd& y) { return Distance::value(at(y, 0), at(y, 1), rest); };
    Vec3 ga, gb;
    Distance::gradient(at(x, 0), at(x, 1), ga, gb);
    Eigen::VectorXd g(6);
    g << ga, gb;
    test::expect_gradient_matches(f, g, x);
  }
}

TEST(Gradients, BendingAngle) {
  for (unsigned seed = 1; seed <= 20; ++seed) {
    const Eigen::VectorXd x = random_points(4, seed);
    auto f = [&](const Eigen::VectorXd& y) { return Bending::angle(at(y, 0), at(y, 1), at(y, 2), at(y, 3)); };
    // Away from the atan2 branch cut at +-pi, where theta is not differentiable.
    if (std::abs(f(x)) > 3.0) continue;
    Vec3 g4[4];
    ASSERT_TRUE(Bending::gradient(at(x, 0), at(x, 1), at(x, 2), at(x, 3), g4[0], g4[1], g4[2], g4[3]));
    Eigen::VectorXd g(12);
    g << g4[0], g4[1], g4[2], g4[3];
    test::expect_gradient_matches(f, g, x, 1e-5);
  }
}

TEST(Gradients, BendingAngleIsZeroWhenFlatAndSignedWhenFolded) {
  // Square a=(0,0,0), b=(1,0,0), wings c=(0.5,1,0) and d=(0.5,-1,z).
  const Vec3 a(0, 0, 0), b(1, 0, 0), c(0.5, 1, 0);
  EXPECT_NEAR(Bending::angle(a, b, c, Vec3(0.5, -1, 0)), 0.0, 1e-15);
  const double up = Bending::angle(a, b, c, Vec3(0.5, -1, 1));
  const double down = Bending::angle(a, b, c, Vec3(0.5, -1, -1));
  EXPECT_NEAR(std::abs(up), M_PI / 4, 1e-12);  // the wing is 45 degrees off the plane
  EXPECT_NEAR(up, -down, 1e-12);
}

TEST(Gradients, PinIsLinear) {
  const Vec3 target(1, 2, 3);
  const Eigen::VectorXd x = random_points(1, 3);
  for (int row = 0; row < 3; ++row) {
    auto f = [&](const Eigen::VectorXd& y) { return Pin::value(at(y, 0), target)[row]; };
    Eigen::VectorXd g = Eigen::VectorXd::Zero(3);
    g[row] = 1;
    test::expect_gradient_matches(f, g, x);
  }
}

// Each projection moves particles along M^-1 grad C by dlambda, as METHODS.md section 4 states.
TEST(Projection, BendingMovesAlongInverseMassWeightedGradient) {
  const Eigen::VectorXd x = random_points(4, 11);
  const double w[4] = {1.0, 0.5, 2.0, 0.0};
  Vec3 g[4], dx[4];
  Bending::gradient(at(x, 0), at(x, 1), at(x, 2), at(x, 3), g[0], g[1], g[2], g[3]);
  const double dl = Bending::project(at(x, 0), at(x, 1), at(x, 2), at(x, 3), w[0], w[1], w[2], w[3], 0.1,
                                     0.0, 0.0, dx[0], dx[1], dx[2], dx[3]);
  for (int k = 0; k < 4; ++k) EXPECT_LT((dx[k] - w[k] * dl * g[k]).norm(), 1e-14);
  // Linearised: C(x + dx) ~ 0 to second order in |dx|.
  Vec3 y[4];
  for (int k = 0; k < 4; ++k) y[k] = at(x, k) + dx[k];
  const double before = Bending::value(at(x, 0), at(x, 1), at(x, 2), at(x, 3), 0.1);
  const double after = Bending::value(y[0], y[1], y[2], y[3], 0.1);
  EXPECT_LT(std::abs(after), 0.5 * std::abs(before));
}

// The distance kernel is one template for double and float lanes (the float instantiation is
// measured in bench/bench_solvers.cpp). On random constraints, float lanes give double's dlambda
// and normal to float precision: a few ulp of float (2^-23 ~ 1.2e-7) relative to the terms'
// magnitude: every input and each of the few operations rounds by at most 2^-24 relative.
TEST(Projection, DistanceFloatLanesMatchDouble) {
  using F = elements::NativeLanes<float>;
  constexpr int W = int(F::size());
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.1, 2.0);
  for (int block = 0; block < 16; ++block) {
    double xa[3][W], xb[3][W], wa[W], wb[W], rest[W], at[W], lam[W];
    for (int l = 0; l < W; ++l) {
      for (int k = 0; k < 3; ++k) xa[k][l] = g(rng), xb[k][l] = g(rng);
      wa[l] = u(rng), wb[l] = l == 0 ? 0.0 : u(rng), rest[l] = u(rng), at[l] = 0.1 * u(rng), lam[l] = 0.1 * g(rng);
    }
    xb[0][1] = xa[0][1], xb[1][1] = xa[1][1], xb[2][1] = xa[2][1];  // a zero-length constraint
    wa[2] = wb[2] = at[2] = 0;                                      // an immovable one
    auto lanes = [](const double* v) { return F([&](auto l) { return float(v[l]); }); };
    elements::V3T<F> n;
    const F dl = Distance::solve<F>({lanes(xa[0]), lanes(xa[1]), lanes(xa[2])}, {lanes(xb[0]), lanes(xb[1]), lanes(xb[2])},
                                    lanes(wa), lanes(wb), lanes(rest), lanes(at), lanes(lam), n);
    for (int l = 0; l < W; ++l) {
      elements::V3 nd;
      const double dld = Distance::solve<double>({xa[0][l], xa[1][l], xa[2][l]}, {xb[0][l], xb[1][l], xb[2][l]}, wa[l], wb[l],
                                                 rest[l], at[l], lam[l], nd);
      // dlambda = (-(len - rest) - at lambda) / denom: its float error is a few ulp of the
      // numerator's terms over denom, plus a few ulp of dlambda itself (8 ulp of 2^-23 allowed).
      const double len = std::sqrt(std::pow(xa[0][l] - xb[0][l], 2) + std::pow(xa[1][l] - xb[1][l], 2) +
                                   std::pow(xa[2][l] - xb[2][l], 2));
      const double denom = wa[l] + wb[l] + at[l];
      const double scale = denom > 0 ? (len + rest[l] + std::abs(at[l] * lam[l])) / denom + std::abs(dld) : 0.0;
      EXPECT_NEAR(double(dl[l]), dld, 8 * 1.2e-7 * scale) << "block " << block << " lane " << l;
      EXPECT_NEAR(double(n.x[l]), nd.x, 1e-6) << "block " << block << " lane " << l;
      EXPECT_NEAR(double(n.y[l]), nd.y, 1e-6);
      EXPECT_NEAR(double(n.z[l]), nd.z, 1e-6);
    }
    EXPECT_EQ(dl[1], 0.0f);
    EXPECT_EQ(n.x[1], 0.0f);
    EXPECT_EQ(dl[2], 0.0f);
  }
}

// The dihedral kernel's branch-free atan2 against libm, in units of the result's ulp: random
// (y, x) over many scales and all four quadrants, the axes, the diagonals (where the argument
// reduction switches) and (0, 0). A Cephes-style reduction with a [4/5] rational keeps the error
// at a few ulp; a wrong coefficient or reduction would show as 1e8 ulp or more.
TEST(LaneMath, Atan2MatchesLibm) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0), scale(-30.0, 30.0);
  double worst = 0;
  auto check = [&](double y, double x) {
    const double got = elements::atan2_lane(y, x), want = std::atan2(y, x);
    const double ulp = std::max(std::abs(std::nextafter(want, 2 * want + 1) - want), 4.9e-324);
    worst = std::max(worst, std::abs(got - want) / ulp);
  };
  for (int k = 0; k < 200000; ++k) {
    const double s = std::pow(10.0, scale(rng));
    check(s * u(rng), s * u(rng));
  }
  for (double t : {0.0, 1e-300, 1e-12, 0.4142135623730950, 0.66, 0.6600000001, 1.0, 1.5, 1e12}) {
    for (double sy : {-1.0, 1.0})
      for (double sx : {-1.0, 1.0}) {
        check(sy * t, sx * 1.0);
        check(sy * 1.0, sx * t);
      }
  }
  EXPECT_EQ(elements::atan2_lane(0.0, 0.0), 0.0);
  EXPECT_LE(worst, 4.0);
  RecordProperty("worst_ulp", std::to_string(worst));
  std::printf("atan2_lane: worst error %.2f ulp\n", worst);
}
