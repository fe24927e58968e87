// Contact between simulated bodies: the distance kernels against brute force and finite
// differences, the sorted grid and the collide stage against brute force, the projection's
// closed forms (distance restored, momentum kept, friction), the scene key, and whole scenes
// (no crossing triangles after folding, a cube held by a trampoline, 1 and 2 threads alike).
#include <gtest/gtest.h>

#include <taut/taut.hpp>

#include "collision/body_contact.hpp"
#include "collision/contacts.hpp"
#include "collision/distance_kernels.hpp"
#include "collision/distance_lanes.hpp"
#include "collision/sorted_grid.hpp"
#include "fd_check.hpp"
#include "test_util.hpp"

#include <algorithm>
#include <functional>
#include <cmath>
#include <random>
#include <set>
#include <tuple>

namespace taut {
namespace {

using namespace collision;

Vec3 random_vec(std::mt19937_64& rng, Real lo, Real hi) {
  std::uniform_real_distribution<Real> u(lo, hi);
  return {u(rng), u(rng), u(rng)};
}

// Brute force: the closest of (N+1)(N+2)/2 barycentric samples. A sample grid of step 1/N puts
// every point of the triangle within diam / N of a sample, and the distance is 1-Lipschitz in
// that point, so the true minimum lies in [brute - diam/N, brute].
TEST(DistanceKernels, PointTriangleAgainstBruteForce) {
  std::mt19937_64 rng(7);
  const int N = 300;
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3 a = random_vec(rng, -1, 1), b = random_vec(rng, -1, 1), c = random_vec(rng, -1, 1);
    const Vec3 p = random_vec(rng, -1.5, 1.5);
    const Real d = std::sqrt(point_triangle_distance2(p, a, b, c));
    Real brute = std::numeric_limits<Real>::infinity();
    for (int i = 0; i <= N; ++i)
      for (int j = 0; i + j <= N; ++j) {
        const Real u = Real(i) / N, v = Real(j) / N;
        brute = std::min(brute, (p - ((1 - u - v) * a + u * b + v * c)).norm());
      }
    const Real diam = std::max({(a - b).norm(), (b - c).norm(), (c - a).norm()});
    EXPECT_LE(d, brute + 1e-12) << "trial " << trial;
    EXPECT_GE(d, brute - diam / N) << "trial " << trial;
    // The weights are a convex combination and give that distance.
    const Vec3 w = closest_point_triangle_weights(p, a, b, c);
    EXPECT_NEAR(w.sum(), 1, 1e-12);
    EXPECT_GE(w.minCoeff(), -1e-12);
  }
}

TEST(DistanceKernels, SegmentSegmentAgainstBruteForce) {
  std::mt19937_64 rng(11);
  const int N = 600;
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3 p0 = random_vec(rng, -1, 1), p1 = random_vec(rng, -1, 1);
    Vec3 q0 = random_vec(rng, -1, 1), q1 = random_vec(rng, -1, 1);
    if (trial % 10 == 0) q1 = q0 + 0.7 * (p1 - p0);  // parallel
    if (trial % 10 == 1) q1 = q0;                    // a point
    const Real d = std::sqrt(segment_segment_distance2(p0, p1, q0, q1));
    Real brute = std::numeric_limits<Real>::infinity();
    for (int i = 0; i <= N; ++i) {
      const Vec3 P = p0 + (Real(i) / N) * (p1 - p0);
      // The closest point of q to P exactly (a clamped projection): N samples on p alone.
      const Vec3 e = q1 - q0;
      const Real t = e.squaredNorm() > 0 ? std::clamp((P - q0).dot(e) / e.squaredNorm(), Real(0), Real(1)) : Real(0);
      brute = std::min(brute, (P - (q0 + t * e)).norm());
    }
    EXPECT_LE(d, brute + 1e-12) << "trial " << trial;
    EXPECT_GE(d, brute - (p1 - p0).norm() / N) << "trial " << trial;
  }
}

// Danskin's gradient against central differences, at random configurations (distance > 0 and a
// unique closest pair with probability 1; the FD step 1e-6 stays in one Voronoi region).
TEST(DistanceKernels, GradientsMatchFiniteDifferences) {
  std::mt19937_64 rng(3);
  auto unpack = [](const Eigen::VectorXd& v, int k) { return Vec3(v.segment<3>(3 * k)); };
  for (int trial = 0; trial < 40; ++trial) {
    Eigen::VectorXd x0(12);
    for (int k = 0; k < 12; ++k) x0[k] = std::uniform_real_distribution<Real>(-1, 1)(rng);
    for (int kind = 0; kind < 2; ++kind) {
      auto f = [&](const Eigen::VectorXd& v) {
        return std::sqrt(kind == 0 ? point_triangle_distance2(unpack(v, 0), unpack(v, 1), unpack(v, 2), unpack(v, 3))
                                   : segment_segment_distance2(unpack(v, 0), unpack(v, 1), unpack(v, 2), unpack(v, 3)));
      };
      std::array<Vec3, 4> g;
      const Real d = kind == 0 ? point_triangle_distance_gradient(unpack(x0, 0), unpack(x0, 1), unpack(x0, 2), unpack(x0, 3), g)
                               : segment_segment_distance_gradient(unpack(x0, 0), unpack(x0, 1), unpack(x0, 2), unpack(x0, 3), g);
      EXPECT_NEAR(d, f(x0), 1e-14);
      Eigen::VectorXd analytic(12);
      for (int k = 0; k < 4; ++k) analytic.segment<3>(3 * k) = g[std::size_t(k)];
      // The gradient's translation invariance: the coefficients sum to zero.
      EXPECT_LT((g[0] + g[1] + g[2] + g[3]).norm(), 1e-14);
      test::expect_gradient_matches(f, analytic, x0, 1e-6);
    }
  }
}

// The branch-free kernels of the detection's batches (distance_lanes.hpp) against the Voronoi
// kernels above (themselves checked against brute force), one pair (T = Real) and one pair a
// lane (T = RealLanes), at random configurations and at the degenerate ones: a zero-area
// triangle (collinear, and a point), a point in the triangle's plane inside and outside it,
// parallel, collinear and point segments, identical segments. Both compute an exact minimum
// (a sliver: its edges, both), so they agree to round-off: 1e-12 of the configuration's size.
TEST(DistanceKernels, LaneKernelsMatchTheScalarKernels) {
  using elements::RealLanes;
  using elements::V3T;
  constexpr int W = int(RealLanes::size());
  std::mt19937_64 rng(17);
  auto v3 = [](const Vec3& v) { return V3T<Real>{v[0], v[1], v[2]}; };
  auto lanes = [](const std::array<Vec3, W>& v) {
    return V3T<RealLanes>{RealLanes([&](auto l) { return v[std::size_t(l)][0]; }),
                          RealLanes([&](auto l) { return v[std::size_t(l)][1]; }),
                          RealLanes([&](auto l) { return v[std::size_t(l)][2]; })};
  };
  int cases = 0;
  for (int trial = 0; trial < 4000; trial += W) {
    std::array<std::array<Vec3, W>, 4> x;  // [particle][lane]
    for (int l = 0; l < W; ++l) {
      std::array<Vec3, 4> c{random_vec(rng, -1, 1), random_vec(rng, -1, 1), random_vec(rng, -1, 1),
                            random_vec(rng, -1, 1)};
      switch ((trial + l) % 12) {
        case 0: c[3] = c[1] + 0.3 * (c[2] - c[1]); break;          // collinear triangle / parallel segments
        case 1: c[2] = c[3] = c[1]; break;                          // a point triangle
        case 2: c[0] = 0.2 * c[1] + 0.3 * c[2] + 0.5 * c[3]; break;  // in the plane, inside
        case 3: c[0] = 1.4 * c[1] - 0.1 * c[2] - 0.3 * c[3]; break;  // in the plane, outside
        case 4: c[1] = c[0]; break;                                 // a point segment p
        case 5: c[3] = c[2]; break;                                 // a point segment q
        case 6: c[1] = c[0], c[3] = c[2]; break;                    // two points
        case 7: c[2] = c[0], c[3] = c[1]; break;                    // the same segment
        case 8: c[2] = c[0] + 2.0 * (c[1] - c[0]), c[3] = c[0] + 3.0 * (c[1] - c[0]); break;  // collinear apart
        default: break;
      }
      for (int q = 0; q < 4; ++q) x[std::size_t(q)][std::size_t(l)] = c[std::size_t(q)];
    }
    const RealLanes pt = point_triangle_distance2_lane(lanes(x[0]), lanes(x[1]), lanes(x[2]), lanes(x[3]));
    const RealLanes ss = segment_segment_distance2_lane(lanes(x[0]), lanes(x[1]), lanes(x[2]), lanes(x[3]));
    for (int l = 0; l < W; ++l) {
      const std::size_t u = std::size_t(l);
      const Vec3 &a = x[0][u], &b = x[1][u], &c = x[2][u], &d = x[3][u];
      const Real size = std::max({a.norm(), b.norm(), c.norm(), d.norm(), Real(1)});
      const Real pt_ref = std::sqrt(point_triangle_distance2(a, b, c, d));
      const Real ss_ref = std::sqrt(segment_segment_distance2(a, b, c, d));
      EXPECT_NEAR(std::sqrt(point_triangle_distance2_lane(v3(a), v3(b), v3(c), v3(d))), pt_ref, 1e-12 * size)
          << "trial " << trial + l;
      EXPECT_NEAR(std::sqrt(Real(pt[l])), pt_ref, 1e-12 * size) << "trial " << trial + l;
      EXPECT_NEAR(std::sqrt(segment_segment_distance2_lane(v3(a), v3(b), v3(c), v3(d))), ss_ref, 1e-12 * size)
          << "trial " << trial + l;
      EXPECT_NEAR(std::sqrt(Real(ss[l])), ss_ref, 1e-12 * size) << "trial " << trial + l;
      ++cases;
    }
  }
  EXPECT_GE(cases, 4000);
  // Closed forms: a point 2 above the unit triangle's interior, and 1 beyond its vertex (3, 0, 0)
  // off the hypotenuse; crossing segments 0.5 apart.
  const V3T<Real> o{0, 0, 0}, ex{3, 0, 0}, ey{0, 3, 0};
  EXPECT_NEAR(point_triangle_distance2_lane(V3T<Real>{0.5, 0.5, 2}, o, ex, ey), 4, 1e-14);
  EXPECT_NEAR(point_triangle_distance2_lane(V3T<Real>{4, 0, 0}, o, ex, ey), 1, 1e-14);
  EXPECT_NEAR(segment_segment_distance2_lane(V3T<Real>{-1, 0, 0}, V3T<Real>{1, 0, 0}, V3T<Real>{0, -1, 0.5},
                                             V3T<Real>{0, 1, 0.5}),
              0.25, 1e-14);
}

// The crossing test against its closed form: the segment's intersection with the triangle's
// plane, s = o0 / (o0 - o1), inside the triangle by barycentric coordinates, away from the
// degenerate cases (margins 1e-6).
TEST(DistanceKernels, SegmentTriangleCrossingAgainstPlaneIntersection) {
  std::mt19937_64 rng(5);
  int crossings = 0, checked = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const Vec3 a = random_vec(rng, -1, 1), b = random_vec(rng, -1, 1), c = random_vec(rng, -1, 1);
    const Vec3 s0 = random_vec(rng, -1, 1), s1 = random_vec(rng, -1, 1);
    const Vec3 n = (b - a).cross(c - a);
    const Real o0 = (s0 - a).dot(n), o1 = (s1 - a).dot(n);
    if (std::abs(o0) < 1e-6 || std::abs(o1) < 1e-6) continue;
    bool expected = false;
    if ((o0 > 0) != (o1 > 0)) {
      const Vec3 q = s0 + (o0 / (o0 - o1)) * (s1 - s0);
      // Barycentric coordinates of q by areas.
      const Real A = n.squaredNorm();
      const Real u = (c - b).cross(q - b).dot(n) / A, v = (a - c).cross(q - c).dot(n) / A, w = 1 - u - v;
      if (std::min({u, v, w}) > -1e-6 && std::min({u, v, w}) < 1e-6) continue;
      expected = u > 0 && v > 0 && w > 0;
    }
    ++checked;
    crossings += expected;
    EXPECT_EQ(segment_crosses_triangle(s0, s1, a, b, c), expected) << "trial " << trial;
  }
  EXPECT_GT(crossings, 100);
  EXPECT_GT(checked, 19000);
  // Two triangles through each other, and apart.
  const std::array<Vec3, 3> t{Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  EXPECT_TRUE(triangles_cross(t, {Vec3(0.2, 0.2, -0.5), Vec3(0.2, 0.2, 0.5), Vec3(2, 2, 0.1)}));
  EXPECT_FALSE(triangles_cross(t, {Vec3(0.2, 0.2, 0.1), Vec3(0.6, 0.2, 0.5), Vec3(0.2, 0.6, 0.1)}));
}

// Every overlapping pair once, and nothing else.
TEST(SortedGrid, PairsMatchBruteForce) {
  std::mt19937_64 rng(13);
  std::size_t total = 0;
  for (int trial = 0; trial < 6; ++trial) {
    std::vector<Box> boxes;
    const int n = 400 + 200 * trial;
    for (int i = 0; i < n; ++i) {
      const Vec3 lo = random_vec(rng, -1, 1);
      const Vec3 size = random_vec(rng, 0, trial % 2 ? 0.3 : 0.1);
      boxes.push_back({lo, lo + size});
    }
    std::set<std::pair<std::uint32_t, std::uint32_t>> brute, found;
    for (std::uint32_t i = 0; i < boxes.size(); ++i)
      for (std::uint32_t j = i + 1; j < boxes.size(); ++j)
        if (boxes[i].overlaps(boxes[j])) brute.insert({i, j});
    SortedGrid grid;
    grid.build(boxes, 0.02 + 0.05 * trial);
    std::size_t reported = 0;
    grid.for_each_pair([](std::uint32_t, std::uint32_t) { return true; },
                       [&](std::uint32_t i, std::uint32_t j) {
                         EXPECT_LT(i, j);
                         found.insert({i, j});
                         ++reported;
                       });
    EXPECT_EQ(reported, found.size()) << "a pair reported twice";
    EXPECT_EQ(found, brute) << "trial " << trial;
    total += brute.size();
  }
  EXPECT_GT(total, 1000u);
}

// Built on two threads (binning in place, the threaded radix sort) the grid reports the same
// pairs in the same order as built on one: 20 000 boxes, past the threads' threshold, and
// radix_sort on threads sorts as the serial one, element for element.
TEST(SortedGrid, BuiltOnTwoThreadsReportsWhatOneThreadBuilds) {
  std::mt19937_64 rng(43);
  std::vector<Box> boxes;
  for (int i = 0; i < 20000; ++i) {
    const Vec3 lo = random_vec(rng, -1, 1);
    boxes.push_back({lo, lo + random_vec(rng, 0, 0.1)});
  }
  std::vector<std::array<std::uint32_t, 2>> pairs[2];
  for (int threads : {1, 2}) {
    SortedGrid grid;
    grid.build(boxes, 0.03, threads);
    grid.for_each_pair([](std::uint32_t, std::uint32_t) { return true; },
                       [&](std::uint32_t i, std::uint32_t j) { pairs[threads - 1].push_back({i, j}); });
  }
  EXPECT_GT(pairs[0].size(), 10000u);
  EXPECT_EQ(pairs[0], pairs[1]);
  std::vector<KeyedIndex> serial, threaded, buffer;
  std::uniform_int_distribution<std::uint64_t> key(0, (std::uint64_t(1) << 40) - 1);
  for (std::uint32_t k = 0; k < 200000; ++k) serial.push_back({(key(rng) & ~std::uint64_t(0xff)) | (k % 7), k});
  threaded = serial;
  std::vector<std::uint32_t> counts;
  radix_sort(serial, buffer, 40);
  radix_sort(threaded, buffer, 40, 2, counts);
  ASSERT_EQ(serial.size(), threaded.size());
  for (std::size_t k = 0; k < serial.size(); ++k) {
    ASSERT_EQ(serial[k].key, threaded[k].key);
    ASSERT_EQ(serial[k].index, threaded[k].index);
  }
  EXPECT_TRUE(std::is_sorted(serial.begin(), serial.end(), [](const KeyedIndex& a, const KeyedIndex& b) { return a.key < b.key; }));
}

// for_each_pair_between (the detection's loop: vertices against triangles, edges against edges)
// against brute force, with boxes that touch exactly (overlapping: the test is <=) and boxes one
// double ulp apart (not): the loop's float copy of the boxes rounds both alike, so it must only
// pre-filter, the double test deciding.
TEST(SortedGrid, PairsBetweenRangesMatchBruteForce) {
  std::mt19937_64 rng(17);
  std::size_t touching = 0, apart = 0, loose_apart = 0;
  for (int trial = 0; trial < 4; ++trial) {
    std::vector<Box> boxes;
    const std::uint32_t n = 600;
    for (std::uint32_t i = 0; i < n; ++i) {
      const Vec3 lo = random_vec(rng, -1, 1);
      boxes.push_back({lo, lo + random_vec(rng, 0.01, 0.2)});
    }
    // Partners of the first boxes: touching on x (lo = the other's hi), or just past it.
    for (std::uint32_t i = 0; i < 100; ++i) {
      Box b = boxes[i];
      const Real w = b.hi[0] - b.lo[0];
      b.lo[0] = boxes[i].hi[0];
      if (i % 2) b.lo[0] = std::nextafter(b.lo[0], Real(10));
      b.hi[0] = b.lo[0] + w;
      boxes[n / 2 + i] = b;
    }
    const std::uint32_t a_lo = 0, a_hi = n / 2, b_lo = n / 2, b_hi = n;
    SortedGrid grid;
    grid.build(boxes, 0.05 + 0.05 * trial);
    for (const bool same : {false, true}) {
      std::set<std::pair<std::uint32_t, std::uint32_t>> brute, found;
      for (std::uint32_t i = a_lo; i < a_hi; ++i)
        for (std::uint32_t j = same ? i + 1 : b_lo; j < (same ? a_hi : b_hi); ++j)
          if (boxes[i].overlaps(boxes[j])) brute.insert({i, j});
      std::size_t reported = 0;
      auto f = [&](std::uint32_t i, std::uint32_t j) {
        found.insert({std::min(i, j), std::max(i, j)});
        ++reported;
      };
      if (same) grid.for_each_pair_between(a_lo, a_hi, a_lo, a_hi, f);
      else grid.for_each_pair_between(a_lo, a_hi, b_lo, b_hi, f);
      EXPECT_EQ(reported, found.size()) << "a pair reported twice";
      EXPECT_EQ(found, brute) << "trial " << trial << (same ? ", within one range" : ", between two");
      if (!same)
        for (std::uint32_t i = 0; i < 100; ++i) (i % 2 ? apart : touching) += brute.count({i, n / 2 + i});
      // exact = false: pairs whose boxes overlap in float (the detection's loop, whose own test
      // decides), each once, every double pair among them (and here the one-ulp-apart partners).
      std::set<std::pair<std::uint32_t, std::uint32_t>> loose, loose_brute;
      std::size_t loose_reported = 0;
      auto g = [&](std::uint32_t i, std::uint32_t j) {
        loose.insert({std::min(i, j), std::max(i, j)});
        ++loose_reported;
      };
      if (same) grid.for_each_pair_between<false>(a_lo, a_hi, a_lo, a_hi, g);
      else grid.for_each_pair_between<false>(a_lo, a_hi, b_lo, b_hi, g);
      auto float_box = [](const Box& b) {
        return Box{b.lo.cast<float>().cast<Real>(), b.hi.cast<float>().cast<Real>()};
      };
      for (std::uint32_t i = a_lo; i < a_hi; ++i)
        for (std::uint32_t j = same ? i + 1 : b_lo; j < (same ? a_hi : b_hi); ++j)
          if (float_box(boxes[i]).overlaps(float_box(boxes[j]))) loose_brute.insert({i, j});
      EXPECT_EQ(loose_reported, loose.size()) << "a pair reported twice";
      EXPECT_TRUE(std::includes(loose_brute.begin(), loose_brute.end(), loose.begin(), loose.end()))
          << "a pair apart in float, trial " << trial;
      EXPECT_TRUE(std::includes(loose.begin(), loose.end(), brute.begin(), brute.end())) << "trial " << trial;
      if (!same)
        for (std::uint32_t i = 1; i < 100; i += 2) loose_apart += loose.count({i, n / 2 + i});
    }
  }
  EXPECT_EQ(touching, 200u) << "boxes touching on one face overlap";
  EXPECT_EQ(apart, 0u);
  EXPECT_GT(loose_apart, 0u) << "a double ulp apart is the same float";
}

// A crumpled cloth: 12 x 12 cells, rest grid, positions thrown about at random (start and
// prediction), so that the surface meets itself everywhere.
struct Crumpled {
  Model model;
  std::vector<Vec3> start, predicted;
};

Crumpled crumpled_cloth(unsigned seed, bool with_rope = false, Real thickness = 0.02) {
  std::string objects = R"([{"name": "c", "type": "cloth", "size": [1, 1], "resolution": [12, 12], "normal": [0, 1, 0]})";
  if (with_rope)
    objects += R"(, {"name": "r", "type": "rope", "start": [-0.5, 0.1, 0], "end": [0.5, 0.1, 0], "segments": 20,
                     "material": {"radius": 0.01}})";
  objects += "]";
  const SceneDesc scene = parse_scene(R"({"name": "k", "objects": )" + objects +
                                          R"(, "contact": {"thickness": )" + std::to_string(thickness) +
                                          R"(, "friction": 0.2}})",
                                      "k.json", ".");
  Crumpled c{build_model(scene), {}, {}};
  std::mt19937_64 rng(seed);
  for (const Vec3& x : c.model.rest_position) {
    const Vec3 s = 0.3 * x + random_vec(rng, -0.15, 0.15);
    c.start.push_back(s);
    c.predicted.push_back(s + random_vec(rng, -0.03, 0.03));
  }
  return c;
}

using PairKey = std::tuple<int, Index, Index, Index, Index>;

PairKey key_of(const SurfaceContact& c) {
  return {int(c.kind), c.particles[0], c.particles[1], c.particles[2], c.particles[3]};
}

// The substep's pair list is a function of x_n and y alone (body_contact.hpp): a lazy or
// repaired detection's list, filtered, equals a fresh detection's, pair for pair in the same
// order, with the same gaps, bit for bit.
void expect_same_list(const std::vector<SurfaceContact>& a, const BodyContactScratch& sa,
                      const std::vector<SurfaceContact>& b, const BodyContactScratch& sb, const std::string& where) {
  ASSERT_EQ(a.size(), b.size()) << where;
  ASSERT_EQ(sa.gap_at_prediction.size(), a.size()) << where;
  ASSERT_EQ(sb.gap_at_prediction.size(), b.size()) << where;
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(key_of(a[k]), key_of(b[k])) << where << ", pair " << k;
    ASSERT_EQ(a[k].distance, b[k].distance) << where << ", pair " << k;
    ASSERT_EQ(sa.gap_at_prediction[k], sb.gap_at_prediction[k]) << where << ", pair " << k;
  }
}

// The collide stage against a brute force over every vertex-triangle and edge-edge pair with the
// rules of body_contact.hpp written out again (boxes over x_n and y grown by radius + thickness,
// the exclusions, the rest neighbourhood, the motion bound): it lists no other pair, and it is
// complete: every pair within the search distance somewhere on the path x_n -> y is listed.
TEST(BodyContact, CollideMatchesBruteForce) {
  // thickness 0.05: the search distance 0.1 exceeds the 1/11 grid spacing, so the rest
  // neighbourhood holds pairs beyond the shared-particle ones and the precomputed list is used.
  for (const auto& [rope, thickness] : {std::pair{false, 0.02}, std::pair{true, 0.02}, std::pair{false, 0.05}}) {
    const Crumpled k = crumpled_cloth(rope ? 2 : 1, rope, thickness);
    const Model& m = k.model;
    const ContactSurface& s = m.contact;
    ASSERT_TRUE(s.enabled());
    ASSERT_EQ(s.triangles.size(), 2u * 11 * 11);  // 12 x 12 particles
    BodyContactScratch scratch;
    std::vector<SurfaceContact> contacts;
    collide_bodies(m, k.start, k.predicted, scratch, contacts);
    std::multiset<PairKey> found;
    for (const auto& c : contacts) found.insert(key_of(c));
    EXPECT_EQ(std::set<PairKey>(found.begin(), found.end()).size(), found.size()) << "a pair listed twice";

    const Real th = s.thickness;
    auto box = [&](std::initializer_list<Index> p, Real grow) {
      Box b{Vec3::Constant(1e300), Vec3::Constant(-1e300)};
      for (Index i : p) {
        b.lo = b.lo.cwiseMin(k.start[i]).cwiseMin(k.predicted[i]);
        b.hi = b.hi.cwiseMax(k.start[i]).cwiseMax(k.predicted[i]);
      }
      b.lo.array() -= grow;
      b.hi.array() += grow;
      return b;
    };
    auto sweep = [&](std::initializer_list<Index> p) {
      Real r = 0;
      for (Index i : p) r = std::max(r, (k.predicted[i] - k.start[i]).norm());
      return r;
    };
    std::set<PairKey> brute;
    std::size_t near_pairs = 0;
    auto consider = [&](SurfaceContact c, Index oa, Index ob, Real ra, Real rb, const Box& A, const Box& B, Real sa, Real sb) {
      if (excluded_pair(m, c.kind, c.particles, oa, ob)) return;
      const auto& p = c.particles;
      const Real search = th + ra + rb + th;
      auto dist = [&](const std::vector<Vec3>& x) { return pair_distance(c.kind, x[p[0]], x[p[1]], x[p[2]], x[p[3]]); };
      if (oa == ob && dist(m.rest_position) <= search) return;
      Real nearest = 1e300;  // on the path x_n -> y, 21 samples
      for (int q = 0; q <= 20; ++q) {
        auto at = [&](Index i) { return Vec3(k.start[i] + (q / Real(20)) * (k.predicted[i] - k.start[i])); };
        nearest = std::min(nearest, pair_distance(c.kind, at(p[0]), at(p[1]), at(p[2]), at(p[3])));
      }
      if (nearest <= search) {
        ++near_pairs;
        EXPECT_TRUE(found.count(key_of(c))) << "a pair within the search distance is missing";
      }
      // A listed pair comes within the search distance (and comes_within's thousandth of the
      // thickness) on its path: 21 samples, each point of the path within 1/40 of it from one,
      // along which d moves at most by the two sweeps.
      if (found.count(key_of(c))) {
        EXPECT_LE(nearest, search + th * 1e-3 + (sa + sb) / 40 + 1e-12) << "listed, never near";
      }
      if (!A.overlaps(B) || dist(k.predicted) - (sa + sb) > search) return;
      brute.insert(key_of(c));
    };
    for (std::size_t v = 0; v < s.vertices.size(); ++v)
      for (std::size_t t = 0; t < s.triangles.size(); ++t) {
        const Index i = s.vertices[v];
        const auto& tri = s.triangles[t];
        consider({{i, tri[0], tri[1], tri[2]}, 0, SurfaceContactKind::vertex_triangle}, s.vertex_object[v],
                 s.triangle_object[t], s.vertex_radius[v], 0, box({i}, s.vertex_radius[v] + th),
                 box({tri[0], tri[1], tri[2]}, th), sweep({i}), sweep({tri[0], tri[1], tri[2]}));
      }
    for (std::size_t e = 0; e < s.edges.size(); ++e)
      for (std::size_t f = e + 1; f < s.edges.size(); ++f) {
        const auto &a = s.edges[e], &b = s.edges[f];
        consider({{a[0], a[1], b[0], b[1]}, 0, SurfaceContactKind::edge_edge}, s.edge_object[e], s.edge_object[f],
                 s.edge_radius[e], s.edge_radius[f], box({a[0], a[1]}, s.edge_radius[e] + th),
                 box({b[0], b[1]}, s.edge_radius[f] + th), sweep({a[0], a[1]}), sweep({b[0], b[1]}));
      }
    // Nothing beyond the rules, and (above) every pair that comes within reach on the path; the
    // detection's own reach filter may leave out pairs the motion bound keeps that stay apart.
    const std::set<PairKey> listed(found.begin(), found.end());
    EXPECT_TRUE(std::includes(brute.begin(), brute.end(), listed.begin(), listed.end()));
    EXPECT_GT(listed.size(), near_pairs / 2);
    EXPECT_GT(near_pairs, 100u);
    if (rope) {
      // The rope takes part: some pair has a particle of it (its radius in the distance).
      const Index first_rope = m.objects[1].first_particle;
      EXPECT_TRUE(std::any_of(contacts.begin(), contacts.end(), [&](const SurfaceContact& c) {
        return c.particles[0] >= first_rope && c.distance > th;
      }));
    }
  }
}

// The precomputed rest neighbourhood (BodyContactScratch::rest_neighbour) against brute force over
// every vertex-triangle and edge-edge pair of one object that shares no particle: listed exactly
// when the rest distance is within the pair's search distance D + thickness. At thickness 0.05
// the search distance 0.1 is beyond the 1/11 spacing of the 12 x 12 cloth, so the list is long.
TEST(BodyContact, RestNeighbourhoodMatchesBruteForce) {
  for (const auto& [rope, thickness] : {std::pair{false, 0.05}, std::pair{true, 0.05}, std::pair{false, 0.02}}) {
    const Crumpled k = crumpled_cloth(3, rope, thickness);
    const ContactSurface& s = k.model.contact;
    const auto& rest = k.model.rest_position;
    BodyContactScratch scratch;
    build_rest_neighbourhood(k.model, scratch);
    const auto nv = std::uint32_t(s.vertices.size()), ne = std::uint32_t(s.edges.size());
    std::set<std::pair<std::uint32_t, std::uint32_t>> brute, listed;
    std::vector<std::pair<std::uint32_t, std::uint32_t>> examined;
    auto test = [&](std::uint32_t i, std::uint32_t j, SurfaceContactKind kind, std::array<Index, 4> p, Index oa, Index ob,
                    Real radii) {
      examined.push_back({i, j});
      if (oa != ob) return;
      const bool shares = kind == SurfaceContactKind::vertex_triangle
                              ? (p[0] == p[1] || p[0] == p[2] || p[0] == p[3])
                              : (p[0] == p[2] || p[0] == p[3] || p[1] == p[2] || p[1] == p[3]);
      if (!shares && pair_distance(kind, rest[p[0]], rest[p[1]], rest[p[2]], rest[p[3]]) <= 2 * s.thickness + radii)
        brute.insert({i, j});
    };
    for (std::uint32_t v = 0; v < nv; ++v)
      for (std::uint32_t t = 0; t < s.triangles.size(); ++t) {
        const auto& tri = s.triangles[t];
        test(v, nv + ne + t, SurfaceContactKind::vertex_triangle, {s.vertices[v], tri[0], tri[1], tri[2]},
             s.vertex_object[v], s.triangle_object[t], s.vertex_radius[v]);
      }
    for (std::uint32_t e = 0; e < ne; ++e)
      for (std::uint32_t f = e + 1; f < ne; ++f)
        test(nv + e, nv + f, SurfaceContactKind::edge_edge, {s.edges[e][0], s.edges[e][1], s.edges[f][0], s.edges[f][1]},
             s.edge_object[e], s.edge_object[f], s.edge_radius[e] + s.edge_radius[f]);
    ASSERT_EQ(scratch.rest_neighbour_first.size(), std::size_t(nv + ne + 1));
    for (std::uint32_t i = 0; i < nv + ne; ++i) {
      EXPECT_TRUE(std::is_sorted(scratch.rest_neighbour.begin() + scratch.rest_neighbour_first[i],
                                 scratch.rest_neighbour.begin() + scratch.rest_neighbour_first[i + 1]));
      for (std::uint32_t q = scratch.rest_neighbour_first[i]; q < scratch.rest_neighbour_first[i + 1]; ++q)
        listed.insert({i, scratch.rest_neighbour[q]});
    }
    EXPECT_EQ(listed, brute) << "thickness " << thickness << " rope " << rope;
    if (thickness > 0.04) EXPECT_GT(brute.size(), 500u);  // the list is exercised
    for (const auto& [i, j] : examined) ASSERT_EQ(rest_neighbours(scratch, i, j), brute.count({i, j}) > 0) << i << " " << j;
  }
}

// Lazy detection: over steps of substeps with motions from tiny to a jump far past the bound,
// collide_bodies reusing its last detection (detect only at a step's first substep and where the
// bound is exceeded) lists, at every substep, no pair a fresh detection of that substep would
// not (CollideMatchesBruteForce checks the fresh one against brute force), and every pair of
// those that comes within the search distance along the substep's path (sampled). Some substeps reuse the detection (it is lazy) and some re-detect mid-step
// (the bound is checked); one of those is a vertex thrown onto a far triangle within one
// substep, whose pair the previous detection's list did not hold: a detection reused without the
// bound check would have missed it.
TEST(BodyContact, LazyDetectionMatchesFreshDetection) {
  Crumpled k = crumpled_cloth(4);
  const Model& m = k.model;
  const ContactSurface& s = m.contact;
  std::mt19937_64 rng(9);
  BodyContactScratch lazy;
  std::vector<SurfaceContact> contacts, fresh_contacts;
  const int steps = 4, substeps = 5;
  const Real h = 0.002;
  std::vector<Vec3> x = k.start, y(x.size());
  std::size_t reused = 0, thrown_caught = 0, checked_close = 0;
  for (int step = 0; step < steps; ++step)
    for (int sub = 0; sub < substeps; ++sub) {
      // Mostly slow (within thickness 0.02 of the anchor over a step), one substep fast.
      const bool fast = (step * substeps + sub) % 7 == 3;
      for (std::size_t i = 0; i < x.size(); ++i) y[i] = x[i] + random_vec(rng, -0.001, 0.001);
      bool thrown_new = false;
      std::array<std::uint32_t, 2> thrown_pair{};
      if (fast) {
        // Vertex 0 onto the centroid of the triangle farthest from it, 0.005 above it.
        const Vec3 p = x[std::size_t(s.vertices[0])];
        std::size_t far = 0;
        Real farthest = -1;
        for (std::size_t t = 0; t < s.triangles.size(); ++t) {
          const Real d = pair_distance(SurfaceContactKind::vertex_triangle, p, x[s.triangles[t][0]], x[s.triangles[t][1]],
                                       x[s.triangles[t][2]]);
          if (d > farthest) farthest = d, far = t;
        }
        const auto& tri = s.triangles[far];
        const Vec3 n = (y[tri[1]] - y[tri[0]]).cross(y[tri[2]] - y[tri[0]]).normalized();
        y[std::size_t(s.vertices[0])] = (y[tri[0]] + y[tri[1]] + y[tri[2]]) / 3 + 0.005 * n;
        thrown_pair = {0, std::uint32_t(s.vertices.size() + s.edges.size() + far)};
        thrown_new = lazy.detected && std::find(lazy.candidates.begin(), lazy.candidates.end(), thrown_pair) ==
                                          lazy.candidates.end();
      }
      const std::size_t before = lazy.detections + lazy.repairs;
      collide_bodies(m, x, y, lazy, contacts, substeps - sub, h, sub == 0);
      if (sub > 0 && lazy.detections + lazy.repairs == before) ++reused;
      BodyContactScratch fresh;
      collide_bodies(m, x, y, fresh, fresh_contacts, substeps - sub, h, true);
      expect_same_list(contacts, lazy, fresh_contacts, fresh, "step " + std::to_string(step) + " substep " + std::to_string(sub));
      std::set<PairKey> a, b;
      for (const auto& c : contacts) a.insert(key_of(c));
      for (const auto& c : fresh_contacts) b.insert(key_of(c));
      EXPECT_EQ(a.size(), contacts.size()) << "a pair listed twice";
      // Nothing a fresh detection would not list, and every pair that comes within the search
      // distance D + thickness somewhere on the path x_n -> y (21 samples).
      EXPECT_TRUE(std::includes(b.begin(), b.end(), a.begin(), a.end())) << "step " << step << " substep " << sub;
      std::size_t close = 0;
      for (const auto& c : fresh_contacts) {
        const auto& p = c.particles;
        Real nearest = 1e300;
        for (int q = 0; q <= 20; ++q) {
          auto at = [&](Index i) { return Vec3(x[i] + (q / Real(20)) * (y[i] - x[i])); };
          nearest = std::min(nearest, pair_distance(c.kind, at(p[0]), at(p[1]), at(p[2]), at(p[3])));
        }
        if (nearest > c.distance + s.thickness) continue;
        ++close;
        EXPECT_TRUE(a.count(key_of(c))) << "step " << step << " substep " << sub << ": a pair within reach is missing";
      }
      checked_close += close;
      if (fast) {
        EXPECT_GT(lazy.detections + lazy.repairs, before) << "a vertex far past its bound must trigger a detection or repair";
        const std::array<Index, 4> want{s.vertices[0], s.triangles[thrown_pair[1] - s.vertices.size() - s.edges.size()][0],
                                        s.triangles[thrown_pair[1] - s.vertices.size() - s.edges.size()][1],
                                        s.triangles[thrown_pair[1] - s.vertices.size() - s.edges.size()][2]};
        const bool listed = std::any_of(contacts.begin(), contacts.end(), [&](const SurfaceContact& c) {
          return c.kind == SurfaceContactKind::vertex_triangle && c.particles == want;
        });
        EXPECT_TRUE(listed) << "the thrown vertex's pair";
        thrown_caught += listed && thrown_new;
      }
      x = y;
    }
  EXPECT_GT(reused, std::size_t(steps * (substeps - 1) / 2)) << "detection should mostly be reused";
  EXPECT_LT(lazy.detections, std::size_t(steps * substeps));
  EXPECT_GT(thrown_caught, 0u) << "no thrown vertex met a pair missing from the reused list";
  EXPECT_GT(checked_close, 1000u);
}

// Repairs of a detection (a few particles past their bounds get new anchors, their primitives'
// pairs are rebuilt from the grid and from the boxes moved before): at every substep a few
// vertices are thrown onto far triangles (some of them the same or neighbouring vertices again,
// so moved boxes meet moved boxes, and one vertex thrown back and forth), one substep throws
// a third of the cloth (beyond the repair limit: a full detection; the next substep too, the
// thrown vertices leaving the paths that carried their throws on). The lists are checked as in
// LazyDetectionMatchesFreshDetection: nothing a fresh detection would not list, every pair that
// comes within the search distance on the path, each pair once.
TEST(BodyContact, RepairedDetectionMatchesFreshDetection) {
  Crumpled k = crumpled_cloth(5);
  const Model& m = k.model;
  const ContactSurface& s = m.contact;
  std::mt19937_64 rng(11);
  BodyContactScratch lazy;
  std::vector<SurfaceContact> contacts, fresh_contacts;
  const int steps = 3, substeps = 8;
  const Real h = 0.002;
  std::vector<Vec3> x = k.start, y(x.size());
  std::size_t checked_close = 0, thrown_close = 0;
  std::uniform_int_distribution<std::size_t> pick_vertex(0, s.vertices.size() - 1), pick_triangle(0, s.triangles.size() - 1);
  for (int step = 0; step < steps; ++step)
    for (int sub = 0; sub < substeps; ++sub) {
      for (std::size_t i = 0; i < x.size(); ++i) y[i] = x[i] + random_vec(rng, -0.001, 0.001);
      const bool many = step == 1 && sub == 5;
      std::vector<std::size_t> thrown;
      if (many) {
        for (std::size_t v = 0; v < s.vertices.size(); v += 3) thrown.push_back(v);
      } else if (sub > 0) {
        thrown = {pick_vertex(rng), pick_vertex(rng), std::size_t(sub % 3)};  // vertices 0-2 again and again
      }
      for (std::size_t v : thrown) {
        const auto& tri = s.triangles[pick_triangle(rng)];
        const Vec3 n = (y[tri[1]] - y[tri[0]]).cross(y[tri[2]] - y[tri[0]]).normalized();
        y[std::size_t(s.vertices[v])] = (y[tri[0]] + y[tri[1]] + y[tri[2]]) / 3 + 0.004 * n;
      }
      const std::size_t detections = lazy.detections, repairs = lazy.repairs;
      collide_bodies(m, x, y, lazy, contacts, substeps - sub, h, sub == 0);
      // The substep after the third is thrown: the new paths carry on the throws (each a jump
      // across the cloth), and those vertices stop, a third of the cloth off its paths: past
      // the repair limit again.
      const bool after_many = step == 1 && sub == 6;
      if (many || after_many) EXPECT_GT(lazy.detections, detections) << "a third of the cloth off its bounds";
      else if (sub > 0) {
        EXPECT_EQ(lazy.detections, detections) << "step " << step << " substep " << sub;
        EXPECT_GT(lazy.repairs, repairs) << "step " << step << " substep " << sub;
      }
      BodyContactScratch fresh;
      collide_bodies(m, x, y, fresh, fresh_contacts, substeps - sub, h, true);
      expect_same_list(contacts, lazy, fresh_contacts, fresh, "step " + std::to_string(step) + " substep " + std::to_string(sub));
      std::set<PairKey> a;
      for (const auto& c : contacts) a.insert(key_of(c));
      EXPECT_EQ(a.size(), contacts.size()) << "a pair listed twice";
      // Nothing beyond the rules (body_contact.hpp; no radii here): boxes over x_n and y grown by
      // the thickness overlap, d(y) - (s_A + s_B) <= D + thickness, not excluded, farther than
      // the search distance at rest (one object: not rest neighbours). (A fresh detection's own reach filter may leave out pairs that a
      // repaired list keeps: its particles' older bounds are wider.)
      for (const auto& c : contacts) {
        const auto& p = c.particles;
        const std::size_t split = c.kind == SurfaceContactKind::vertex_triangle ? 1 : 2;
        Box A{Vec3::Constant(1e300), Vec3::Constant(-1e300)}, B = A;
        Real sa = 0, sb = 0;
        for (std::size_t q = 0; q < 4; ++q) {
          Box& X = q < split ? A : B;
          X.lo = X.lo.cwiseMin(x[p[q]]).cwiseMin(y[p[q]]);
          X.hi = X.hi.cwiseMax(x[p[q]]).cwiseMax(y[p[q]]);
          (q < split ? sa : sb) = std::max(q < split ? sa : sb, (y[p[q]] - x[p[q]]).norm());
        }
        A.lo.array() -= s.thickness, A.hi.array() += s.thickness, B.lo.array() -= s.thickness, B.hi.array() += s.thickness;
        EXPECT_TRUE(A.overlaps(B));
        EXPECT_LE(pair_distance(c.kind, y[p[0]], y[p[1]], y[p[2]], y[p[3]]) - (sa + sb), c.distance + s.thickness + 1e-12);
        EXPECT_FALSE(excluded_pair(m, c.kind, p, 0, 0));
        const auto& r = m.rest_position;
        EXPECT_GT(pair_distance(c.kind, r[p[0]], r[p[1]], r[p[2]], r[p[3]]), c.distance + s.thickness);
      }
      for (const auto& c : fresh_contacts) {
        const auto& p = c.particles;
        Real nearest = 1e300;
        for (int q = 0; q <= 20; ++q) {
          auto at = [&](Index i) { return Vec3(x[i] + (q / Real(20)) * (y[i] - x[i])); };
          nearest = std::min(nearest, pair_distance(c.kind, at(p[0]), at(p[1]), at(p[2]), at(p[3])));
        }
        if (nearest > c.distance + s.thickness) continue;
        ++checked_close;
        const bool listed = a.count(key_of(c)) > 0;
        EXPECT_TRUE(listed) << "step " << step << " substep " << sub << ": a pair within reach is missing";
        for (std::size_t v : thrown)
          if (!many && (p[0] == s.vertices[v] || p[1] == s.vertices[v] || p[2] == s.vertices[v] || p[3] == s.vertices[v]))
            thrown_close += listed;
      }
      x = y;
    }
  EXPECT_EQ(lazy.detections, std::size_t(steps + 2));  // each step's first substep, the many-thrown one and the next
  EXPECT_GT(lazy.repairs, std::size_t(steps * (substeps - 1) - 3));
  EXPECT_GT(thrown_close, 50u) << "the thrown vertices' pairs within reach";
  EXPECT_GT(checked_close, 1000u);
}

// The list carried across steps (collide_bodies never told to detect, as the step pipeline
// calls it): a crumpled cloth translating as a whole with a jitter of 0.3 mm (the list is
// carried into each new step: extend), then one step whose two halves move against each other
// by 1 cm a substep (past every budget: a detection), then a step where a few vertices are
// thrown onto far triangles (repairs after an extension), then the jitter again. At every
// substep the list equals a fresh detection's pair for pair, in order, with the same gaps (so
// a step's pairs do not depend on the detection they came from, and a checkpoint resumes bit
// for bit without one); a fresh detection is itself checked against brute force above.
TEST(BodyContact, ListCarriedAcrossStepsMatchesFreshDetection) {
  Crumpled k = crumpled_cloth(8);
  const Model& m = k.model;
  const ContactSurface& s = m.contact;
  std::mt19937_64 rng(17);
  BodyContactScratch lazy;
  std::vector<SurfaceContact> contacts, fresh_contacts;
  const int steps = 8, substeps = 4;
  const Real h = 0.002;
  const Vec3 shift(0.004, -0.006, 0.002);
  std::vector<Vec3> x = k.start, y(x.size());
  std::uniform_int_distribution<std::size_t> pick_vertex(0, s.vertices.size() - 1), pick_triangle(0, s.triangles.size() - 1);
  std::size_t extensions_while_translating = 0, listed = 0;
  for (int step = 0; step < steps; ++step)
    for (int sub = 0; sub < substeps; ++sub) {
      for (std::size_t i = 0; i < x.size(); ++i) {
        y[i] = x[i] + shift + random_vec(rng, -0.0003, 0.0003);
        if (step == 3) y[i] += Vec3(m.rest_position[i].x() < 0 ? 0.01 : -0.01, 0, 0);  // the halves
      }
      if (step == 5 && sub > 0)
        for (int q = 0; q < 3; ++q) {
          const auto& tri = s.triangles[pick_triangle(rng)];
          const Vec3 n = (y[tri[1]] - y[tri[0]]).cross(y[tri[2]] - y[tri[0]]).normalized();
          y[std::size_t(s.vertices[pick_vertex(rng)])] = (y[tri[0]] + y[tri[1]] + y[tri[2]]) / 3 + 0.004 * n;
        }
      const std::size_t detections = lazy.detections, extensions = lazy.extensions, repairs = lazy.repairs;
      collide_bodies(m, x, y, lazy, contacts, substeps - sub, h, false);
      const std::string where = "step " + std::to_string(step) + " substep " + std::to_string(sub);
      if (step == 0 && sub == 0) {
        EXPECT_EQ(lazy.detections, 1u);
      }
      if (sub > 0 && step != 5) {
        EXPECT_EQ(lazy.detections, detections) << where;
        EXPECT_EQ(lazy.extensions, extensions) << where;
      }
      if (sub == 0 && step > 0 && step != 3 && step != 4) {
        EXPECT_EQ(lazy.detections, detections) << where << ": the jitter fits the carried bounds";
        EXPECT_EQ(lazy.extensions, extensions + 1) << where;
        ++extensions_while_translating;
      }
      if (step == 3 && sub == 0) {
        EXPECT_GT(lazy.detections, detections) << where << ": the halves' motion";
      }
      if (step == 5 && sub > 0) {
        EXPECT_GT(lazy.repairs + lazy.detections, repairs + detections) << where;
      }
      BodyContactScratch fresh;
      collide_bodies(m, x, y, fresh, fresh_contacts, substeps - sub, h, true);
      expect_same_list(contacts, lazy, fresh_contacts, fresh, where);
      listed += contacts.size();
      x = y;
    }
  EXPECT_GE(extensions_while_translating, 5u);
  EXPECT_GT(listed, 1000u);
}

// A detection on several threads (the grid's cells in parts, each part's pairs listed apart and
// joined in order) lists the same pairs, rooms and rates, in the same order, as on one, and the
// substep's filter on several threads (the list, ~80 000 pairs here, in parts) keeps the same
// pairs with the same gaps. (Up to 4 threads: at 7 on two cores LeakSanitizer reports 4 320
// bytes that libomp allocates for its threads and never frees, with no frame of taut's.)
TEST(BodyContact, ThreadedDetectionListsTheSamePairs) {
  for (const bool rope : {false, true}) {
    const Crumpled k = crumpled_cloth(rope ? 21 : 20, rope, 0.03);
    BodyContactScratch one;
    std::vector<SurfaceContact> one_contacts;
    collide_bodies(k.model, k.start, k.predicted, one, one_contacts, 3, 0.002, true, 1);
    ASSERT_GT(one.candidates.size(), 20000u);  // long enough for the threaded filter
    for (const int threads : {2, 3, 4}) {
      BodyContactScratch many;
      std::vector<SurfaceContact> many_contacts;
      collide_bodies(k.model, k.start, k.predicted, many, many_contacts, 3, 0.002, true, threads);
      EXPECT_EQ(many.candidates, one.candidates) << threads << " threads";
      EXPECT_EQ(many.candidate_room, one.candidate_room) << threads << " threads";
      EXPECT_EQ(many.candidate_rate, one.candidate_rate) << threads << " threads";
      expect_same_list(many_contacts, many, one_contacts, one, std::to_string(threads) + " threads");
    }
  }
}

// A cloth moving as a whole (a common translation of 0.1 a substep, plus a jitter of 1 mm each
// way): the detection's bounds leave the common motion out (body_contact.cpp, common_velocity
// and outside_bound), so every step lists its pairs once, at its first substep, about as many
// as the same cloth jittering in place lists (bounds from the full motion would cover the
// step's 0.8 of translation and list nearly every pair), and the list stays complete: every pair that comes within
// the search distance on the path x_n -> y is listed, none beyond the rules (checked as in
// RepairedDetectionMatchesFreshDetection). Also with the cloth's first row held still: its
// motion is then no translation (the held particles move against the common one, and take
// their bound from that), and the list must stay complete all the same.
TEST(BodyContact, TranslatedClothKeepsItsDetection) {
  for (const bool held : {false, true}) {
    Crumpled k = crumpled_cloth(6);
    const Model& m = k.model;
    const ContactSurface& s = m.contact;
    std::mt19937_64 rng(13);
    BodyContactScratch lazy;
    std::vector<SurfaceContact> contacts, fresh_contacts;
    const int steps = 2, substeps = 8;
    const Real h = 0.002;
    const Vec3 shift(0.05, -0.08, 0.03);
    std::vector<Vec3> x = k.start, y(x.size());
    // The same cloth and jitter without the translation (x less the translation so far).
    BodyContactScratch still;
    std::vector<Vec3> xs(x.size()), ys(x.size());
    std::vector<SurfaceContact> still_contacts;
    std::size_t checked_close = 0;
    int moved = 0;  // substeps translated so far
    for (int step = 0; step < steps; ++step)
      for (int sub = 0; sub < substeps; ++sub) {
        for (std::size_t i = 0; i < x.size(); ++i)
          y[i] = held && i < 12 ? x[i] : Vec3(x[i] + shift + random_vec(rng, -0.001, 0.001));
        const std::size_t detections = lazy.detections, repairs = lazy.repairs;
        collide_bodies(m, x, y, lazy, contacts, substeps - sub, h, sub == 0);
        if (!held && sub > 0) {
          EXPECT_EQ(lazy.detections, detections) << "step " << step << " substep " << sub;
          EXPECT_EQ(lazy.repairs, repairs) << "step " << step << " substep " << sub;
        }
        if (!held) {
          for (std::size_t i = 0; i < x.size(); ++i) {
            xs[i] = x[i] - Real(moved) * shift;
            ys[i] = y[i] - Real(moved + 1) * shift;
          }
          collide_bodies(m, xs, ys, still, still_contacts, substeps - sub, h, sub == 0);
          if (sub == 0) {
            EXPECT_GT(still.candidates.size(), 100u);
            EXPECT_LE(lazy.candidates.size(), still.candidates.size() + still.candidates.size() / 2)
                << "step " << step << ": the translation listed more pairs than the jitter alone";
          }
          ++moved;
        }
        BodyContactScratch fresh;
        collide_bodies(m, x, y, fresh, fresh_contacts, substeps - sub, h, true);
        expect_same_list(contacts, lazy, fresh_contacts, fresh, "step " + std::to_string(step) + " substep " + std::to_string(sub));
        std::set<PairKey> a;
        for (const auto& c : contacts) a.insert(key_of(c));
        EXPECT_EQ(a.size(), contacts.size()) << "a pair listed twice";
        for (const auto& c : contacts) {
          const auto& p = c.particles;
          const std::size_t split = c.kind == SurfaceContactKind::vertex_triangle ? 1 : 2;
          Box A{Vec3::Constant(1e300), Vec3::Constant(-1e300)}, B = A;
          Real sa = 0, sb = 0;
          for (std::size_t q = 0; q < 4; ++q) {
            Box& X = q < split ? A : B;
            X.lo = X.lo.cwiseMin(x[p[q]]).cwiseMin(y[p[q]]);
            X.hi = X.hi.cwiseMax(x[p[q]]).cwiseMax(y[p[q]]);
            (q < split ? sa : sb) = std::max(q < split ? sa : sb, (y[p[q]] - x[p[q]]).norm());
          }
          A.lo.array() -= s.thickness, A.hi.array() += s.thickness, B.lo.array() -= s.thickness, B.hi.array() += s.thickness;
          EXPECT_TRUE(A.overlaps(B));
          EXPECT_LE(pair_distance(c.kind, y[p[0]], y[p[1]], y[p[2]], y[p[3]]) - (sa + sb), c.distance + s.thickness + 1e-12);
          EXPECT_FALSE(excluded_pair(m, c.kind, p, 0, 0));
          const auto& r = m.rest_position;
          EXPECT_GT(pair_distance(c.kind, r[p[0]], r[p[1]], r[p[2]], r[p[3]]), c.distance + s.thickness);
        }
        for (const auto& c : fresh_contacts) {
          const auto& p = c.particles;
          Real nearest = 1e300;
          for (int q = 0; q <= 20; ++q) {
            auto at = [&](Index i) { return Vec3(x[i] + (q / Real(20)) * (y[i] - x[i])); };
            nearest = std::min(nearest, pair_distance(c.kind, at(p[0]), at(p[1]), at(p[2]), at(p[3])));
          }
          if (nearest > c.distance + s.thickness) continue;
          ++checked_close;
          EXPECT_TRUE(a.count(key_of(c))) << "step " << step << " substep " << sub << ": a pair within reach is missing";
        }
        x = y;
      }
    if (!held) {
      EXPECT_EQ(lazy.detections, std::size_t(steps)) << "one detection a step";
    }
    EXPECT_GT(checked_close, 1000u);
  }
}

// The bound on each pair's relative motion along the anchor paths (body_contact.hpp): two
// sheets 0.3 apart, each on a straight path at its own constant velocity (a common approach,
// a slide of one across the other, and a turn of each about its normal, so the particles of
// one sheet move alike but not identically), meet within the search distance at the step's
// last substeps. Every particle stays on its anchor path, so the step's first detection must
// list the pairs that meet: no repair, no other detection. A brute force over every
// vertex-triangle and edge-edge pair checks at every substep that each pair within the
// search distance somewhere on x_n -> y (21 samples) is listed, and each listed pair of the
// detection against the rule itself (d(P) - K rate - (B_A + B_B) <= D + thickness, rate =
// r_A + r_B + |c_A - c_B| from each side's velocities about their box's middle c). A rule that left the relative motion out of
// the reach (the per-particle bounds alone cover about 0.11 of the 0.27 the sheets close), or
// a room that did not shrink with the substeps, misses pairs here.
TEST(BodyContact, PairsClosingOnTheirPathsAreListedAtDetection) {
  const SceneDesc scene = parse_scene(
      R"({"name": "k", "objects": [{"name": "a", "type": "cloth", "size": [1, 1], "resolution": [12, 12], "normal": [0, 1, 0]},
                                   {"name": "b", "type": "cloth", "size": [1, 1], "resolution": [12, 12], "normal": [0, 1, 0]}],
          "contact": {"thickness": 0.02, "friction": 0.2}})",
      "k.json", ".");
  const Model m = build_model(scene);
  const ContactSurface& s = m.contact;
  const Real D = s.thickness, search = D + s.thickness;
  const int steps = 2, substeps = 8;
  const Real h = 0.002;
  // Sheet a above at +0.15 sliding along x, sheet b below at -0.15, each turning about y; the
  // gap of 0.3 closes by 0.27 over the first step (to 0.03, inside the search distance 0.04
  // from substep 7 on), the second step goes on to 0.012 apart.
  const Index na = m.objects[0].particle_count;
  std::vector<Vec3> x(m.particle_count()), w(m.particle_count());
  for (std::size_t i = 0; i < x.size(); ++i) {
    const bool top = Index(i) < na;
    const Vec3 r = m.rest_position[i];
    x[i] = r + Vec3(0, top ? 0.15 : -0.15, 0);
    const Vec3 turn = Vec3(0, top ? 0.02 : -0.015, 0).cross(r);
    w[i] = Vec3(top ? 0.01 : 0, top ? -0.27 / 16 : 0.27 / 16, 0) + turn;
  }
  std::vector<Vec3> y(x.size());
  BodyContactScratch lazy;
  std::vector<SurfaceContact> contacts;
  std::size_t within = 0, listed_at_detection = 0;
  const std::size_t nv = s.vertices.size(), ne = s.edges.size();
  for (int step = 0; step < steps; ++step)
    for (int sub = 0; sub < substeps; ++sub) {
      const Real slow = step == 0 ? 1 : Real(0.1);  // the second step closes 0.018 more
      for (std::size_t i = 0; i < x.size(); ++i) y[i] = x[i] + slow * w[i];
      collide_bodies(m, x, y, lazy, contacts, substeps - sub, h, sub == 0);
      EXPECT_EQ(lazy.repairs, 0u) << "step " << step << " substep " << sub << ": every particle is on its path";
      if (sub == 0) {
        // Each listed pair by the rule, from the scratch's anchors, velocities and bounds.
        listed_at_detection += lazy.candidates.size();
        for (const auto& [i, j] : lazy.candidates) {
          const bool vt = i < nv;
          std::array<Index, 4> p;
          if (vt) p = {s.vertices[i], s.triangles[j - nv - ne][0], s.triangles[j - nv - ne][1], s.triangles[j - nv - ne][2]};
          else p = {s.edges[i - nv][0], s.edges[i - nv][1], s.edges[j - nv][0], s.edges[j - nv][1]};
          const SurfaceContactKind kind = vt ? SurfaceContactKind::vertex_triangle : SurfaceContactKind::edge_edge;
          // Each side's velocity ball: the middle c of the box of its w, the largest |w - c|.
          const std::size_t split = vt ? 1 : 2;
          Vec3 c[2];
          Real r[2] = {0, 0}, ba = 0, bb = 0;
          for (std::size_t side = 0; side < 2; ++side) {
            const std::size_t first = side ? split : 0, last = side ? 4 : split;
            Vec3 lo = lazy.anchor_velocity[p[first]], hi = lo;
            for (std::size_t q = first; q < last; ++q)
              lo = lo.cwiseMin(lazy.anchor_velocity[p[q]]), hi = hi.cwiseMax(lazy.anchor_velocity[p[q]]);
            c[side] = (lo + hi) / 2;
            for (std::size_t q = first; q < last; ++q)
              r[side] = std::max(r[side], (lazy.anchor_velocity[p[q]] - c[side]).norm());
          }
          for (std::size_t q = 0; q < 4; ++q) (q < split ? ba : bb) = std::max(q < split ? ba : bb, lazy.bound[p[q]]);
          const Real rate = r[0] + r[1] + (c[0] - c[1]).norm();
          const Real d0 = pair_distance(kind, x[p[0]], x[p[1]], x[p[2]], x[p[3]]);
          // (the list's slack is the thickness and a thousandth of it: comes_within's tolerance)
          EXPECT_LE(d0 - substeps * rate - (ba + bb), D + s.thickness * (1 + 1e-3) + 1e-12);
        }
      }
      std::set<PairKey> a;
      for (const auto& c : contacts) a.insert(key_of(c));
      EXPECT_EQ(a.size(), contacts.size()) << "a pair listed twice";
      // Brute force: every pair, its path's boxes first (a lower bound on its distance).
      auto check = [&](SurfaceContactKind kind, const std::array<Index, 4>& p, Index oa, Index ob, std::uint32_t i,
                       std::uint32_t j) {
        if (excluded_pair(m, kind, p, oa, ob) || (oa == ob && rest_neighbours(lazy, i, j))) return;
        const std::size_t split = kind == SurfaceContactKind::vertex_triangle ? 1 : 2;
        Box A{Vec3::Constant(1e300), Vec3::Constant(-1e300)}, B = A;
        for (std::size_t q = 0; q < 4; ++q) {
          Box& X = q < split ? A : B;
          X.lo = X.lo.cwiseMin(x[p[q]]).cwiseMin(y[p[q]]);
          X.hi = X.hi.cwiseMax(x[p[q]]).cwiseMax(y[p[q]]);
        }
        A.lo.array() -= search, A.hi.array() += search;
        if (!A.overlaps(B)) return;
        Real nearest = 1e300;
        for (int q = 0; q <= 20; ++q) {
          auto at = [&](Index u) { return Vec3(x[u] + (q / Real(20)) * (y[u] - x[u])); };
          nearest = std::min(nearest, pair_distance(kind, at(p[0]), at(p[1]), at(p[2]), at(p[3])));
        }
        if (nearest > search) return;
        ++within;
        EXPECT_TRUE(a.count({int(kind), p[0], p[1], p[2], p[3]}))
            << "step " << step << " substep " << sub << ": a pair within reach is missing";
      };
      for (std::size_t v = 0; v < nv; ++v)
        for (std::size_t t = 0; t < s.triangles.size(); ++t) {
          const auto& tri = s.triangles[t];
          check(SurfaceContactKind::vertex_triangle, {s.vertices[v], tri[0], tri[1], tri[2]}, s.vertex_object[v],
                s.triangle_object[t], std::uint32_t(v), std::uint32_t(nv + ne + t));
        }
      for (std::size_t e = 0; e < ne; ++e)
        for (std::size_t f = e + 1; f < ne; ++f)
          check(SurfaceContactKind::edge_edge, {s.edges[e][0], s.edges[e][1], s.edges[f][0], s.edges[f][1]},
                s.edge_object[e], s.edge_object[f], std::uint32_t(nv + e), std::uint32_t(nv + f));
      x = y;
    }
  EXPECT_EQ(lazy.detections, std::size_t(steps));
  EXPECT_GT(within, 2000u) << "the sheets must meet";
  EXPECT_GT(listed_at_detection, within / 4);
}

// Gravity's reach in the motion bound b (body_contact.hpp): over the K substeps a detection
// covers, a particle in free fall from rest (semi-implicit Euler, x_sigma = x_0 + g h^2
// sigma (sigma + 1) / 2) departs from its straight anchor path x_0 + sigma (y - x_0) by
// |g| h^2 sigma (sigma - 1) / 2, at most |g| h^2 K (K - 1) / 2. Half the sheet falls so, half
// rests (y = x), so no common translation takes the fall out: the bound must cover the fall (no
// repair, one detection), and its gravity term is 5/4 of that departure, no more (the former
// |g| (K h)^2 / 2 was 5/4 of K / (K - 1) times it).
TEST(BodyContact, MotionBoundCoversAFreeFallExactly) {
  const SceneDesc scene = parse_scene(
      R"({"name": "g", "objects": [{"name": "a", "type": "cloth", "size": [1, 1], "resolution": [12, 12], "normal": [0, 1, 0]}],
          "contact": {"thickness": 1e-5}})",
      "g.json", ".");
  const Model m = build_model(scene);
  const ContactSurface& s = m.contact;
  const int substeps = 8;
  const Real h = 0.01, g = m.gravity.norm();
  ASSERT_GT(g, 0);
  std::vector<Vec3> x0 = m.rest_position, x = x0, y(x.size());
  auto falls = [&](std::size_t i) { return x0[i][0] > 0; };
  auto at = [&](std::size_t i, int sigma) {
    return falls(i) ? Vec3(x0[i] + m.gravity * (h * h * sigma * (sigma + 1) / 2)) : x0[i];
  };
  BodyContactScratch scratch;
  std::vector<SurfaceContact> contacts;
  for (int sub = 0; sub < substeps; ++sub) {
    for (std::size_t i = 0; i < x.size(); ++i) y[i] = at(i, sub + 1);
    collide_bodies(m, x, y, scratch, contacts, substeps - sub, h, sub == 0);
    if (sub == 0) {
      const Real departure = g * h * h * substeps * (substeps - 1) / 2;  // at sigma = K
      Real falling = 0, resting = 0;
      for (Index i : s.vertices) {
        const std::size_t u = std::size_t(i);
        // b less its room (thickness / 2) and its velocity term (5/4 of a quarter of K |w - v|)
        const Real velocity = Real(1.25) * Real(0.25) * substeps *
                              (scratch.anchor_velocity[u] - scratch.detect_velocity).norm();
        const Real gravity_term = scratch.bound[u] - s.thickness / 2 - velocity;
        (falls(u) ? falling : resting) = std::max(falls(u) ? falling : resting, gravity_term);
      }
      EXPECT_NEAR(falling, Real(1.25) * departure, 1e-12);
      EXPECT_NEAR(resting, Real(1.25) * departure, 1e-12);
    }
    EXPECT_EQ(scratch.repairs, 0u) << "substep " << sub << ": the fall stays within its bound";
    x = y;
  }
  EXPECT_EQ(scratch.detections, 1u);
}

// One vertex-triangle contact in the face region: the projection restores the gap D exactly
// (every particle moves along the fixed normal and the closest point's weights b are held, so
// the gap (p - sum b_k x_k) . n is linear in dlambda; the corners move by different amounts, so
// the triangle tilts and its true distance differs at second order), keeps
// linear momentum (sum_k m_k dx_k = n dlambda sum_k c_k = 0), and a vertex that crossed the face
// since x_n goes back to the side it came from.
// The substep's pair filter on the pair's own relative motion (body_contact.cpp: d(y) - (r_A +
// r_B + |c_A - c_B|) > D + thickness drops the pair). Two sheets 0.05 apart, beyond the search
// distance 0.04, tilted 45 degrees (so their boxes, 0.05 / sqrt 2 apart on two axes, overlap),
// slide together 0.03 a substep in their plane while a third sheet far off stays still: each
// sweeps 0.03 and moves 0.01 against the mean motion, so the bounds on the sweeps (0.05 - 0.06)
// and on the motion against the mean (0.05 - 0.02) keep their pairs; the pair's rate is 0, so
// it is no pair. Then the lower sheet also rises 0.02 towards the other in the substep, to 0.03
// apart, inside the search distance: every pair that comes within it on the path (21 samples)
// is a contact.
TEST(BodyContact, SheetsSlidingTogetherAreNoPairs) {
  const SceneDesc scene = parse_scene(
      R"({"name": "k", "objects": [{"name": "a", "type": "cloth", "size": [1, 1], "resolution": [12, 12], "normal": [1, 1, 0]},
                                   {"name": "b", "type": "cloth", "size": [1, 1], "resolution": [12, 12], "normal": [1, 1, 0]},
                                   {"name": "c", "type": "cloth", "size": [1, 1], "resolution": [12, 12], "normal": [1, 1, 0]}],
          "contact": {"thickness": 0.02, "friction": 0.2}})",
      "k.json", ".");
  const Model m = build_model(scene);
  const ContactSurface& s = m.contact;
  const Real search = s.thickness + s.thickness;
  const Index n = m.objects[0].particle_count;
  std::vector<Vec3> x(m.particle_count()), y(x.size());
  const Vec3 normal = Vec3(1, 1, 0).normalized(), slide(0, 0, 0.03);  // slide: in the sheets' plane
  auto object_of = [&](Index i) { return int(i / n); };
  for (std::size_t i = 0; i < x.size(); ++i) {
    const int o = object_of(Index(i));
    x[i] = m.rest_position[i] + (o == 0 ? 0.05 : o == 1 ? 0.0 : 2.0) * normal;
    y[i] = o == 2 ? x[i] : Vec3(x[i] + slide);
  }
  auto between_sheets = [&](const std::vector<SurfaceContact>& contacts) {
    std::size_t count = 0;
    for (const auto& c : contacts) count += object_of(c.particles[0]) != object_of(c.particles[3]);
    return count;
  };
  BodyContactScratch scratch;
  std::vector<SurfaceContact> contacts;
  collide_bodies(m, x, y, scratch, contacts, 1, 0.01, true);
  EXPECT_GT(scratch.candidates.size(), 1000u);  // listed at detection (its bounds have room) ...
  EXPECT_EQ(between_sheets(contacts), 0u);      // ... and no pair of the substep
  // The lower sheet rises 0.02 as it slides: the pairs that come within reach are there.
  for (std::size_t i = 0; i < x.size(); ++i)
    if (object_of(Index(i)) == 1) y[i] += 0.02 * normal;
  collide_bodies(m, x, y, scratch, contacts, 1, 0.01, true);
  std::set<PairKey> found;
  for (const auto& c : contacts) found.insert(key_of(c));
  std::size_t near = 0;
  auto check = [&](SurfaceContact c) {
    const auto& p = c.particles;
    if (object_of(p[0]) == object_of(p[3]) || object_of(p[0]) == 2 || object_of(p[3]) == 2) return;
    Real nearest = 1e300;
    for (int q = 0; q <= 20; ++q) {
      auto at = [&](Index i) { return Vec3(x[i] + (q / Real(20)) * (y[i] - x[i])); };
      nearest = std::min(nearest, pair_distance(c.kind, at(p[0]), at(p[1]), at(p[2]), at(p[3])));
    }
    if (nearest > search) return;
    ++near;
    EXPECT_TRUE(found.count(key_of(c))) << "a pair within the search distance is missing";
  };
  for (std::size_t v = 0; v < s.vertices.size(); ++v)
    for (const auto& t : s.triangles) check({{s.vertices[v], t[0], t[1], t[2]}, 0, SurfaceContactKind::vertex_triangle});
  for (std::size_t e = 0; e < s.edges.size(); ++e)
    for (std::size_t f = e + 1; f < s.edges.size(); ++f)
      check({{s.edges[e][0], s.edges[e][1], s.edges[f][0], s.edges[f][1]}, 0, SurfaceContactKind::edge_edge});
  EXPECT_GT(near, 1000u);
}

TEST(BodyContact, ProjectionRestoresDistanceAndMomentum) {
  const std::array<Real, 4> w{1 / 0.5, 1 / 3.0, 1 / 3.0, 1 / 3.0};
  const Real D = 0.01;
  for (bool crossed : {false, true}) {
    std::array<Vec3, 4> x0{Vec3(0.2, 0.1, 0.3), Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 0, 1)};
    std::array<Vec3, 4> x = x0;
    x[0].y() = crossed ? -0.004 : 0.004;  // 0.004 from the face: inside D, above or below
    std::array<Vec3, 4> dx;
    const Vec3 b = closest_point_triangle_weights(x[0], x[1], x[2], x[3]);
    ASSERT_GT(b.minCoeff(), 0);  // the face region
    ASSERT_TRUE(project_surface_contact(SurfaceContactKind::vertex_triangle, D, 0, x, x0, w, dx));
    EXPECT_NEAR(x[0].y() - (b[0] * x[1] + b[1] * x[2] + b[2] * x[3]).y(), D, 1e-15) << "crossed " << crossed;
    EXPECT_GT(x[0].y(), 0) << "back on the side it came from";
    Vec3 momentum = Vec3::Zero();
    for (int k = 0; k < 4; ++k) momentum += dx[std::size_t(k)] / w[std::size_t(k)];
    EXPECT_LT(momentum.norm(), 1e-16);
  }
  // Apart by more than D: nothing moves.
  {
    const std::array<Vec3, 4> x0{Vec3(0.2, 0.1, 0.3), Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 0, 1)};
    std::array<Vec3, 4> x = x0, dx;
    EXPECT_FALSE(project_surface_contact(SurfaceContactKind::vertex_triangle, D, 0, x, x0, w, dx));
    EXPECT_EQ(x, x0);
  }
  // Two edges crossed since x_n: pushed back to the start's side, D apart.
  std::array<Vec3, 4> e0{Vec3(-1, 0.05, 0), Vec3(1, 0.05, 0), Vec3(0, 0, -1), Vec3(0, 0, 1)};
  std::array<Vec3, 4> e = e0;
  e[0].y() = e[1].y() = -0.002;
  std::array<Vec3, 4> dx;
  ASSERT_TRUE(project_surface_contact(SurfaceContactKind::edge_edge, D, 0, e, e0, {1, 1, 1, 1}, dx));
  EXPECT_NEAR(e[0].y() - e[2].y(), D, 1e-15);
  EXPECT_NEAR(e[1].y() - e[3].y(), D, 1e-15);
}

// Friction (Macklin et al. 2014 eq. 24): a relative tangential slip below mu times the
// penetration is removed whole (sticks); above, by mu times the penetration (slides).
TEST(BodyContact, FrictionSticksBelowAndSlidesAboveTheCone) {
  const Real D = 0.01, mu = 0.5;
  const std::array<Real, 4> w{1, 0, 0, 0};  // a vertex on a fixed triangle: the slip is the vertex's
  for (Real slip : {0.001, 0.02}) {
    const std::array<Vec3, 4> x0{Vec3(0.2, 0.02, 0.3), Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 0, 1)};
    std::array<Vec3, 4> x = x0;
    x[0] += Vec3(slip, -0.018, 0);  // 0.002 above the face: penetration 0.008
    std::array<Vec3, 4> dx;
    ASSERT_TRUE(project_surface_contact(SurfaceContactKind::vertex_triangle, D, mu, x, x0, w, dx));
    const Real depth = D - 0.002;
    const Real expected = slip < mu * depth ? 0 : slip - mu * depth;
    EXPECT_NEAR(x[0].x() - x0[0].x(), expected, 1e-15) << "slip " << slip;
    EXPECT_NEAR(x[0].y(), D, 1e-15);
  }
}

TEST(BodyContact, SceneKeyDefaultsAndValidation) {
  const std::string cloth = R"("objects": [{"type": "cloth"}])";
  const SceneDesc none = parse_scene("{" + cloth + "}", "s.json", ".");
  EXPECT_FALSE(none.contact.has_value());
  EXPECT_FALSE(build_model(none).contact.enabled());
  const SceneDesc d = parse_scene("{" + cloth + R"(, "contact": {}})", "s.json", ".");
  ASSERT_TRUE(d.contact.has_value());
  EXPECT_TRUE(d.contact->self);
  EXPECT_TRUE(d.contact->objects);
  EXPECT_EQ(d.contact->thickness, 0.004);
  EXPECT_EQ(d.contact->friction, 0.0);
  const SceneDesc off = parse_scene("{" + cloth + R"(, "contact": {"self": false, "objects": false}})", "s.json", ".");
  EXPECT_FALSE(build_model(off).contact.enabled());
  for (const auto& [block, path] : std::vector<std::pair<std::string, std::string>>{
           {R"({"thickness": 0})", "s.json:contact.thickness"},
           {R"({"thickness": -0.01})", "s.json:contact.thickness"},
           {R"({"thickness": "thin"})", "s.json:contact.thickness"},
           {R"({"self": 1})", "s.json:contact.self"},
           {R"({"objects": "yes"})", "s.json:contact.objects"},
           {R"({"friction": -1})", "s.json:contact.friction"},
           {R"({"frction": 0.3})", "s.json:contact.frction"},
           {R"(true)", "s.json:contact"}}) {
    try {
      parse_scene("{" + cloth + R"(, "contact": )" + block + "}", "s.json", ".");
      ADD_FAILURE() << block << " was accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.where(), path) << block << ": " << e.what();
    }
  }
}

// Every solver takes contact between bodies (the registry's list and takes_body_contact agree:
// test_body_barrier.cpp's WhoTakesContact): a compliant cloth every energy solver takes, and
// for fast-projection (hard constraints only) an inextensible one.
TEST(BodyContact, EverySolverTakesIt) {
  const SceneDesc scene = parse_scene(R"({"objects": [{"type": "cloth", "bending": "isometric",
    "material": {"young": 1e5, "thickness": 0.001}}], "contact": {}})", "s.json", ".");
  const Model model = build_model(scene);
  for (const char* name : {"pbd", "xpbd", "newton", "quasi-newton", "vbd", "projective", "stable-constrained"}) {
    SolverDesc d = scene.solver;
    d.name = name;
    EXPECT_NO_THROW(make_solver(d, model)) << name;
  }
  const SceneDesc hard = parse_scene(R"({"solver": {"name": "fast-projection"}, "objects": [{"type": "cloth",
    "bending": "none", "material": {"density": 0.2}}], "contact": {}})", "s.json", ".");
  const Model hard_model = build_model(hard);
  EXPECT_NO_THROW(make_solver(hard.solver, hard_model));
}

// Fast projection's collision filter on the pairs between bodies: an inextensible rope dropped
// across another lying on the ground. At every frame the two ropes' segments stay more than
// their radii apart, and at the end the dropped rope lies on the other where they cross (its
// middle particle at least the two radii above the other's); without `contact` it falls
// through to the ground.
TEST(BodyContactScenes, FastProjectionRopeLandsOnRope) {
  const std::string ropes = R"({"name": "ropes", "dt": 0.016666666666666666, "frames": 40, "gravity": [0, -9.81, 0],
    "solver": {"name": "fast-projection", "iterations": 100, "tolerance": 1e-9, "substeps": 4},
    "objects": [
      {"name": "under", "type": "rope", "start": [-0.5, 0.01, 0], "end": [0.5, 0.01, 0], "segments": 20,
       "material": {"density": 0.1, "radius": 0.005}},
      {"name": "over", "type": "rope", "start": [0, 0.08, -0.5], "end": [0, 0.08, 0.5], "segments": 20,
       "material": {"density": 0.1, "radius": 0.005}}],
    "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "friction": 0.5, "margin": 0.005}])";
  auto closest = [](const Model& model, const std::vector<Vec3>& x) {
    Real d = 1e300;
    const Index a = model.objects[0].first_particle, b = model.objects[1].first_particle;
    for (Index i = 0; i < 20; ++i)
      for (Index j = 0; j < 20; ++j)
        d = std::min(d, std::sqrt(segment_segment_distance2(x[std::size_t(a + i)], x[std::size_t(a + i + 1)],
                                                             x[std::size_t(b + j)], x[std::size_t(b + j + 1)])));
    return d;
  };
  auto run = [&](const std::string& json, Real& nearest) {
    const SceneDesc scene = parse_scene(json, "ropes.json", ".");
    const Model model = build_model(scene);
    auto solver = make_solver(scene.solver, model);
    State state = initial_state(model);
    nearest = 1e300;
    for (int f = 1; f <= scene.frames; ++f) {
      const StepReport report = step_frame(*solver, model, state, step_options(scene, 1));
      EXPECT_EQ(report.status, StepStatus::ok) << "frame " << f;
      nearest = std::min(nearest, closest(model, state.position));
    }
    const Vec3 under = state.position[std::size_t(model.objects[0].first_particle + 10)];
    const Vec3 over = state.position[std::size_t(model.objects[1].first_particle + 10)];
    return over.y() - under.y();
  };
  Real nearest = 0;
  const Real gap = run(ropes + R"(, "contact": {"self": false, "objects": true, "thickness": 0.002}})", nearest);
  std::printf("fast projection ropes: nearest segments %.4g m, final gap at the crossing %.4g m\n", nearest, gap);
  EXPECT_GT(nearest, 0.01) << "the ropes' radii overlap";
  EXPECT_GE(gap, 0.01 * (1 - 1e-6));
  Real bare_nearest = 0;
  EXPECT_LT(run(ropes + "}", bare_nearest), 0.005) << "without contact the rope should fall to the ground";
}

}  // namespace
}  // namespace taut

namespace taut {
namespace {

struct SceneRun {
  std::vector<std::size_t> crossing;  // per checked frame
  std::size_t most_contacts = 0;      // vertex-triangle + edge-edge, largest over the frames
  State state;
};

// Runs a scene (its own step loop is the run loop's step_frame), counting crossing triangle pairs
// every `check_every` frames and at the end.
SceneRun run_scene(const SceneDesc& scene, int frames, int check_every, int threads = 1,
                   const std::function<void(const State&)>& on_frame = nullptr) {
  const Model model = build_model(scene);
  auto solver = make_solver(scene.solver, model);
  SceneRun r{{}, 0, initial_state(model)};
  const StepOptions options = step_options(scene, threads);
  collision::BodyContactScratch scratch;
  for (int f = 1; f <= frames; ++f) {
    const StepReport report = step_frame(*solver, model, r.state, options);
    EXPECT_EQ(report.status, StepStatus::ok) << "frame " << f;
    r.most_contacts = std::max(r.most_contacts, report.vertex_triangle_contacts + report.edge_edge_contacts);
    if (on_frame) on_frame(r.state);
    if (f % check_every == 0 || f == frames)
      r.crossing.push_back(collision::count_crossing_triangles(model, r.state.position, scratch));
  }
  return r;
}

// The fold scene: the cloth lands edge first and falls into folds on itself. With contact no
// two of its triangles cross at any checked frame (the exact-sign test); the same cloth without
// the `contact` block passes through itself (so the check can fail). No particle is ever below
// the ground's margin (3 mm): the collider contacts come after the pairs in every iteration, so
// a layer pushed down by the one above ends the substep on the ground, not in it (with the
// pairs last, the bottom layer sank up to 2 mm into the ground while the folds formed).
TEST(BodyContactScenes, FoldedClothHasNoCrossingTriangles) {
  SceneDesc scene = load_scene("cloth_fold");
  Real lowest = 1e9;
  const SceneRun with = run_scene(scene, scene.frames, 10, 1, [&](const State& s) {
    for (const Vec3& x : s.position) lowest = std::min(lowest, x.y());
  });
  for (std::size_t k = 0; k < with.crossing.size(); ++k) EXPECT_EQ(with.crossing[k], 0u) << "check " << k;
  EXPECT_GE(lowest, 0.003 - 1e-12) << "a particle inside the ground";
  EXPECT_GT(with.most_contacts, 500u) << "the cloth never folded onto itself";
  // Folded: the cloth's height is a fraction of its 1 m size.
  Real top = -1e9;
  for (const Vec3& x : with.state.position) top = std::max(top, x.y());
  EXPECT_LT(top, 0.3);
  scene.contact.reset();
  const SceneRun without = run_scene(scene, scene.frames, scene.frames);
  EXPECT_GT(without.crossing.back(), 0u) << "without contact the fold should cross itself";
}

// The trampoline: the soft cube lands on the cloth held at its border, bounces on it and stays
// above it: no triangle pair crosses at any checked frame, and at every frame the cube's lowest
// particle is above the cloth's lowest, while the cloth gives under it; without contact the cube
// falls through.
TEST(BodyContactScenes, CubeDoesNotPassThroughTrampoline) {
  SceneDesc scene = load_scene("trampoline");
  auto lowest = [](const State& s, const ObjectRange& o) {
    Real y = 1e9;
    for (Index i = o.first_particle; i < o.first_particle + o.particle_count; ++i) y = std::min(y, s.position[i].y());
    return y;
  };
  const Model model = build_model(scene);
  Real deepest = 1e9;
  int through = 0;
  const SceneRun with = run_scene(scene, scene.frames, 10, 1, [&](const State& s) {
    const Real cloth_low = lowest(s, model.objects[0]);
    deepest = std::min(deepest, cloth_low);
    through += lowest(s, model.objects[1]) <= cloth_low;
  });
  for (std::size_t k = 0; k < with.crossing.size(); ++k) EXPECT_EQ(with.crossing[k], 0u) << "check " << k;
  EXPECT_GT(with.most_contacts, 100u);
  EXPECT_EQ(through, 0) << "frames with the cube's lowest particle below the cloth";
  EXPECT_LT(deepest, 0.45) << "the trampoline did not give under the cube";
  scene.contact.reset();
  const SceneRun without = run_scene(scene, 60, 60);
  EXPECT_LT(lowest(without.state, model.objects[1]), lowest(without.state, model.objects[0]));
}

// The cape: pinned at the shoulders of a capsule torso (with capsule legs and a sphere head),
// all carried along the same keyed path (run off, turn, stop). At every frame no particle is
// inside the moving body or the ground (each particle's signed distance > 0: max_penetration
// below the smallest margin), no triangle pair crosses at any checked frame, and the pinned row
// ends on the path's last key. Without the body's colliders the cape swings through the torso when it stops, so
// the check can fail.
TEST(BodyContactScenes, CapeStaysOutsideTheMovingBody) {
  SceneDesc scene = load_scene("cape");
  const Model model = build_model(scene);
  Real smallest_margin = 1e9;
  for (const Collider& c : model.colliders) smallest_margin = std::min(smallest_margin, c.margin);
  Real worst = 0;
  const SceneRun with = run_scene(scene, scene.frames, 20, 1, [&](const State& s) {
    worst = std::max(worst, collision::max_penetration(model, s.position, s.time));
  });
  for (std::size_t k = 0; k < with.crossing.size(); ++k) EXPECT_EQ(with.crossing[k], 0u) << "check " << k;
  EXPECT_LT(worst, smallest_margin) << "a particle inside the body or the ground";
  // The pinned row at its rest place moved by the last key's translation (held from 2.9 s on).
  const Vec3 last(0.85, 0, 3.9);
  for (std::size_t j = 0; j < model.pins.size(); ++j) {
    const Index i = model.pins.particle[j];
    EXPECT_LT((with.state.position[std::size_t(i)] - (model.rest_position[std::size_t(i)] + last)).norm(), 1e-12) << i;
  }
  // The same run without the body (every collider but the ground): the cape ends up through it.
  SceneDesc bare = scene;
  std::erase_if(bare.colliders, [](const ColliderDesc& c) { return c.type != ColliderType::plane; });
  Real through = 0;
  run_scene(bare, scene.frames, scene.frames, 1,
            [&](const State& s) { through = std::max(through, collision::max_penetration(model, s.position, s.time)); });
  EXPECT_GT(through, smallest_margin) << "without the body the cape should pass through where it was";
}

// A cloth thrown fast (2.5 m/s: 42 mm a frame, 4.2 mm a substep, inside the 6 mm thickness)
// onto a cloth held at two sides: it moves more than the search distance within every frame, so a detection reused over the frame without its motion bound
// would miss the pairs it meets; with the bound no two triangles cross at any frame and the
// sheet stays above the net, and without contact it falls through (so the check can fail).
TEST(BodyContactScenes, FastClothOntoClothDoesNotCross) {
  SceneDesc scene = parse_scene(R"({"name": "throw", "dt": 0.016666666666666666, "frames": 24, "gravity": [0, -9.81, 0],
    "solver": {"name": "xpbd", "scheme": "gauss-seidel", "iterations": 5, "substeps": 10},
    "objects": [
      {"name": "net", "type": "cloth", "size": [0.6, 0.6], "resolution": [20, 20], "center": [0, 0.3, 0], "normal": [0, 1, 0],
       "material": {"density": 0.2, "young": 1e6, "poisson": 0.3, "thickness": 0.001},
       "pin": [{"box_min": [-0.31, 0.29, -0.31], "box_max": [-0.29, 0.31, 0.31]},
               {"box_min": [0.29, 0.29, -0.31], "box_max": [0.31, 0.31, 0.31]}]},
      {"name": "sheet", "type": "cloth", "size": [0.4, 0.4], "resolution": [14, 14], "center": [0.02, 0.4, 0.01],
       "normal": [0, 1, 0], "velocity": [0, -2.5, 0],
       "material": {"density": 0.2, "young": 1e6, "poisson": 0.3, "thickness": 0.001}}],
    "contact": {"self": true, "objects": true, "thickness": 0.006, "friction": 0.2}})", "throw.json", ".");
  const Model model = build_model(scene);
  auto mean_y = [&](const State& st, const ObjectRange& o) {
    Real y = 0;
    for (Index i = o.first_particle; i < o.first_particle + o.particle_count; ++i) y += st.position[i].y();
    return y / Real(o.particle_count);
  };
  const SceneRun with = run_scene(scene, scene.frames, 1);
  for (std::size_t k = 0; k < with.crossing.size(); ++k) EXPECT_EQ(with.crossing[k], 0u) << "frame " << k + 1;
  EXPECT_GT(with.most_contacts, 100u) << "the sheet never reached the net";
  EXPECT_GT(mean_y(with.state, model.objects[1]), mean_y(with.state, model.objects[0])) << "the sheet went through";
  scene.contact.reset();
  const SceneRun without = run_scene(scene, scene.frames, scene.frames);
  EXPECT_LT(mean_y(without.state, model.objects[1]), mean_y(without.state, model.objects[0]))
      << "without contact the sheet should pass through the net";
}

// The same bits on 1 and 2 threads with contacts (the pairs are projected on one thread in the
// broad phase's order; the constraint colours are thread-count independent already).
TEST(BodyContactScenes, BitwiseIdenticalOnOneAndTwoThreads) {
  const SceneDesc scene = load_scene("cloth_fold", {"objects.0.resolution=[40,40]", "frames=22"});
  const SceneRun one = run_scene(scene, scene.frames, scene.frames, 1);
  const SceneRun two = run_scene(scene, scene.frames, scene.frames, 2);
  EXPECT_GT(one.most_contacts, 100u);
  ASSERT_EQ(one.state.position.size(), two.state.position.size());
  for (std::size_t i = 0; i < one.state.position.size(); ++i) {
    ASSERT_EQ(one.state.position[i], two.state.position[i]) << "particle " << i;
    ASSERT_EQ(one.state.velocity[i], two.state.velocity[i]) << "particle " << i;
  }
}

// The same on a mesh collider with self-contact, past the sizes where the collide stage
// searches the particles in parts (2048) and a repair relists its boxes in parts (64): the
// torus drape at 50 x 50 (2601 particles), through its landing on the torus (frame ~14).
TEST(BodyContactScenes, MeshColliderDrapeBitwiseIdenticalOnOneAndTwoThreads) {
  SceneDesc scene = load_scene("torus_drape", {"objects.0.resolution=[50,50]", "frames=26"});
  scene.contact = ContactDesc{};
  const SceneRun one = run_scene(scene, scene.frames, scene.frames, 1);
  const SceneRun two = run_scene(scene, scene.frames, scene.frames, 2);
  EXPECT_GT(one.most_contacts, 100u) << "the cloth never met itself";
  ASSERT_EQ(one.state.position.size(), two.state.position.size());
  for (std::size_t i = 0; i < one.state.position.size(); ++i) {
    ASSERT_EQ(one.state.position[i], two.state.position[i]) << "particle " << i;
    ASSERT_EQ(one.state.velocity[i], two.state.velocity[i]) << "particle " << i;
  }
}

}  // namespace
}  // namespace taut
