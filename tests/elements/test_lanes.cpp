// The lane kernels against the scalar kernels, lane by lane, for every lane type the solvers can
// be built with: RealLanes (native_simd<double>, or FixedLanes with TAUT_PORTABLE_LANES) and
// FixedLanes of 2, 4 and 8 doubles. The formulas are the same text, so lanes and scalars differ
// only where the compiler contracts a*b+c into an FMA in one and not the other: a few ulp of the
// intermediates. The geometry is well conditioned (|C| and the gradients O(1)), so 1e-12
// relative is thousands of ulp of margin and still far below any real error.
// (Regression: under clang, libstdc++'s where() on AVX-512 masks chose one value for all lanes,
// so every lane of Distance::solve returned 0; see lane_math.hpp, select.)
#include "elements/bending.hpp"
#include "elements/distance.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

using namespace taut;
using elements::Bending;
using elements::Distance;
using elements::select;
using elements::V3;
using elements::V3T;

namespace {

constexpr double kRoundOff = 1e-12;

template <class L>
class Lanes : public ::testing::Test {};
using LaneTypes = ::testing::Types<elements::RealLanes, elements::FixedLanes<double, 2>,
                                   elements::FixedLanes<double, 4>, elements::FixedLanes<double, 8>>;
TYPED_TEST_SUITE(Lanes, LaneTypes);

template <class L>
constexpr int width() {
  return int(L::size());
}

// Lane l of a lane vector built from W scalars.
template <class L>
L lanes_of(const double* v) {
  return L([&](auto l) { return v[int(l)]; });
}
template <class L, int W>
V3T<L> lanes_of(const V3 (&p)[W]) {
  double x[W], y[W], z[W];
  for (int l = 0; l < W; ++l) x[l] = p[l].x, y[l] = p[l].y, z[l] = p[l].z;
  return {lanes_of<L>(x), lanes_of<L>(y), lanes_of<L>(z)};
}

void expect_near(double lane, double scalar, const char* what, int l) {
  EXPECT_NEAR(lane, scalar, kRoundOff * (1 + std::abs(scalar))) << what << ", lane " << l;
}

}  // namespace

// Each lane takes its own branch: alternating masks, all set, none set.
TYPED_TEST(Lanes, SelectIsPerLane) {
  using L = TypeParam;
  constexpr int W = width<L>();
  double a[W], b[W];
  for (int l = 0; l < W; ++l) a[l] = 10 + l, b[l] = -1 - l;
  const L la = lanes_of<L>(a), lb = lanes_of<L>(b);
  const L index([](auto l) { return double(int(l)); });
  const L odd = select(index > L(0.5) && !(index > L(1.5)), L(1.0), L(0.0));  // lane 1 only
  for (int l = 0; l < W; ++l) EXPECT_EQ(double(odd[l]), l == 1 ? 1.0 : 0.0) << "lane " << l;
  for (double cut : {-1.0, 0.5, 2.5, double(W)}) {
    const L r = select(index < L(cut), la, lb);
    for (int l = 0; l < W; ++l) EXPECT_EQ(double(r[l]), l < cut ? a[l] : b[l]) << "cut " << cut << ", lane " << l;
  }
}

TYPED_TEST(Lanes, DistanceMatchesScalar) {
  using L = TypeParam;
  constexpr int W = width<L>();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1), pos(0.1, 2);
  for (int block = 0; block < 64; ++block) {
    V3 xa[W], xb[W];
    double wa[W], wb[W], rest[W], at[W], lam[W];
    for (int l = 0; l < W; ++l) {
      xa[l] = {u(rng), u(rng), u(rng)};
      xb[l] = {u(rng), u(rng), u(rng)};
      wa[l] = pos(rng), wb[l] = pos(rng), rest[l] = pos(rng), at[l] = 0.1 * pos(rng), lam[l] = u(rng);
    }
    // Degenerate lanes the kernel must zero: coincident ends, and both ends immovable (PBD).
    if (block % 4 == 1) xb[0] = xa[0];
    if (block % 4 == 2) wa[W - 1] = wb[W - 1] = at[W - 1] = 0;
    V3T<L> n;
    const L dl = Distance::solve<L>(lanes_of<L, W>(xa), lanes_of<L, W>(xb), lanes_of<L>(wa), lanes_of<L>(wb),
                                    lanes_of<L>(rest), lanes_of<L>(at), lanes_of<L>(lam), n);
    for (int l = 0; l < W; ++l) {
      V3 ns;
      const double ds = Distance::solve<double>(xa[l], xb[l], wa[l], wb[l], rest[l], at[l], lam[l], ns);
      expect_near(dl[l], ds, "dlambda", l);
      expect_near(n.x[l], ns.x, "n.x", l);
      expect_near(n.y[l], ns.y, "n.y", l);
      expect_near(n.z[l], ns.z, "n.z", l);
    }
    if (block % 4 == 1) {
      EXPECT_EQ(double(dl[0]), 0.0);
    }
    if (block % 4 == 2) {
      EXPECT_EQ(double(dl[W - 1]), 0.0);
    }
  }
}

TYPED_TEST(Lanes, BendingMatchesScalar) {
  using L = TypeParam;
  constexpr int W = width<L>();
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> u(-1, 1), pos(0.1, 2);
  for (int block = 0; block < 64; ++block) {
    V3 x[4][W];
    double w[4][W], rest[W], at[W], lam[W];
    for (int l = 0; l < W; ++l) {
      // A hinge on edge (a, b) along x with wing tips c, d off the edge on either side, folded
      // by a random angle: every branch of the angle (all four quadrants of atan2).
      const double fold = 3 * u(rng);
      x[0][l] = {0.1 * u(rng), 0.1 * u(rng), 0.1 * u(rng)};
      x[1][l] = {1 + 0.1 * u(rng), 0.1 * u(rng), 0.1 * u(rng)};
      x[2][l] = {0.5 + 0.3 * u(rng), 1, 0.1 * u(rng)};
      x[3][l] = {0.5 + 0.3 * u(rng), -std::cos(fold), std::sin(fold)};
      for (auto& wk : w) wk[l] = pos(rng);
      rest[l] = 2 * u(rng), at[l] = 0.1 * pos(rng), lam[l] = u(rng);
    }
    if (block % 4 == 1) x[2][0] = x[0][0];  // zero-area wing: gradient and dlambda 0
    V3T<L> g[4];
    const L dl = Bending::solve<L>(lanes_of<L, W>(x[0]), lanes_of<L, W>(x[1]), lanes_of<L, W>(x[2]),
                                   lanes_of<L, W>(x[3]), lanes_of<L>(w[0]), lanes_of<L>(w[1]), lanes_of<L>(w[2]),
                                   lanes_of<L>(w[3]), lanes_of<L>(rest), lanes_of<L>(at), lanes_of<L>(lam), g[0], g[1],
                                   g[2], g[3]);
    for (int l = 0; l < W; ++l) {
      V3 gs[4];
      const double ds = Bending::solve<double>(x[0][l], x[1][l], x[2][l], x[3][l], w[0][l], w[1][l], w[2][l], w[3][l],
                                               rest[l], at[l], lam[l], gs[0], gs[1], gs[2], gs[3]);
      expect_near(dl[l], ds, "dlambda", l);
      for (int k = 0; k < 4; ++k) {
        expect_near(g[k].x[l], gs[k].x, "gradient x", l);
        expect_near(g[k].y[l], gs[k].y, "gradient y", l);
        expect_near(g[k].z[l], gs[k].z, "gradient z", l);
      }
    }
    if (block % 4 == 1) {
      EXPECT_EQ(double(dl[0]), 0.0);
    }
  }
}

TYPED_TEST(Lanes, Atan2MatchesScalar) {
  using L = TypeParam;
  constexpr int W = width<L>();
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int block = 0; block < 64; ++block) {
    double y[W], x[W];
    for (int l = 0; l < W; ++l) y[l] = u(rng), x[l] = u(rng);
    if (block == 0) y[0] = x[0] = 0;
    const L r = elements::atan2_lane(lanes_of<L>(y), lanes_of<L>(x));
    for (int l = 0; l < W; ++l) expect_near(r[l], elements::atan2_lane(y[l], x[l]), "atan2", l);
  }
}
