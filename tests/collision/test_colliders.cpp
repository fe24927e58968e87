// Collider shapes, the mesh collider's closest points and hierarchy, moving colliders and
// friction, against brute force and closed forms.
#include <gtest/gtest.h>

#include <taut/taut.hpp>

#include "collision/contacts.hpp"
#include "collision/mesh_collider.hpp"
#include "test_util.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>

namespace taut {
namespace {

using collision::signed_distance;

Vec3 random_vec(std::mt19937_64& rng, Real lo, Real hi) {
  std::uniform_real_distribution<Real> u(lo, hi);
  return {u(rng), u(rng), u(rng)};
}

// The signed distance is 1-Lipschitz with gradient n wherever it is differentiable: a central
// difference of step e matches n to O(e^2 * curvature); we skip points within 10 e of a kink
// (the medial axis), where the difference straddles two branches.
void expect_gradient_is_normal(const Collider& c, const Vec3& x, Real e = 1e-7) {
  Vec3 n;
  signed_distance(c, x, n);
  Vec3 fd;
  for (int k = 0; k < 3; ++k) {
    Vec3 xp = x, xm = x, dummy;
    xp[k] += e;
    xm[k] -= e;
    fd[k] = (signed_distance(c, xp, dummy) - signed_distance(c, xm, dummy)) / (2 * e);
  }
  EXPECT_NEAR((fd - n).norm(), 0, 1e-6) << "at " << x.transpose() << " fd " << fd.transpose() << " n " << n.transpose();
  EXPECT_NEAR(n.norm(), 1, 1e-12);
}

Model model_of(const std::string& json) { return build_model(test::scene_from_json(json)); }

std::string cloth_json(const std::string& colliders, const std::string& extra = "") {
  return R"({"name": "t", "dt": 0.01, "frames": 1, "objects": [{"type": "cloth", "resolution": [2, 2], "center": [0, 5, 0]}],
    "colliders": )" + colliders + extra + "}";
}

// Capsule: d = min over the axis segment of |x - p| - r, here by dense sampling of the segment
// (sampling step s: the sampled minimum exceeds the exact one by at most s^2 / (8 dist), the
// sagitta of the chord; we allow s).
TEST(Colliders, CapsuleDistanceIsTheSegmentDistanceMinusTheRadius) {
  const Model m = model_of(cloth_json(R"([{"type": "capsule", "a": [0.1, 0.2, -0.3], "b": [0.7, -0.4, 0.5], "radius": 0.25}])"));
  const Collider& c = m.colliders[0];
  std::mt19937_64 rng(3);
  const int samples = 20000;
  const Real step = (c.b - c.a).norm() / samples;
  for (int trial = 0; trial < 300; ++trial) {
    const Vec3 x = random_vec(rng, -1, 1.5);
    Real brute = std::numeric_limits<Real>::infinity();
    for (int s = 0; s <= samples; ++s) brute = std::min(brute, (x - (c.a + (c.b - c.a) * (Real(s) / samples))).norm());
    Vec3 n;
    const Real d = signed_distance(c, x, n);
    EXPECT_LE(d, brute - c.radius + 1e-12);
    EXPECT_GE(d, brute - c.radius - step);
    if (std::abs(d + c.radius) > 1e-3) expect_gradient_is_normal(c, x);
  }
  // a == b: a sphere.
  const Model s = model_of(cloth_json(R"([{"type": "capsule", "a": [0, 1, 0], "b": [0, 1, 0], "radius": 0.5}])"));
  Vec3 n;
  EXPECT_NEAR(signed_distance(s.colliders[0], Vec3(0, 1, 2), n), 1.5, 1e-15);
  EXPECT_NEAR((n - Vec3(0, 0, 1)).norm(), 0, 1e-15);
}

// A closed OBJ box (12 outward triangles) as a mesh collider has the exact signed distance of
// the box collider: two independent codes (per-axis box formula; Ericson closest points with
// the pseudonormal sign) agree to rounding, outside, inside at any depth, and rotated.
TEST(Colliders, BoxDistanceEqualsTheClosedMeshOfTheSameBox) {
  const std::string dir = ::testing::TempDir() + "/taut_box_mesh";
  std::filesystem::create_directories(dir);
  {
    std::ofstream f(dir + "/cube.obj");
    f << "v -0.5 -0.5 -0.5\nv 0.5 -0.5 -0.5\nv 0.5 0.5 -0.5\nv -0.5 0.5 -0.5\n"
         "v -0.5 -0.5 0.5\nv 0.5 -0.5 0.5\nv 0.5 0.5 0.5\nv -0.5 0.5 0.5\n"
         "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 3 4 8 7\nf 2 3 7 6\nf 1 5 8 4\n";
  }
  const SceneDesc scene = parse_scene(R"({"name": "t", "dt": 0.01, "objects": [{"type": "cloth", "resolution": [2, 2], "center": [0, 5, 0]}],
    "colliders": [{"type": "box", "center": [0.2, -0.1, 0.3], "size": [0.6, 0.4, 1.2], "rotate": [30, -20, 50]},
                  {"type": "mesh", "file": "cube.obj", "translate": [0.2, -0.1, 0.3], "scale": [0.6, 0.4, 1.2], "rotate": [30, -20, 50]}]})",
                                      "t.json", dir);
  const Model m = build_model(scene);
  const Collider& box = m.colliders[0];
  const Collider& mesh = m.colliders[1];
  ASSERT_TRUE(mesh.mesh->closed);
  std::mt19937_64 rng(5);
  int inside = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Vec3 x = box.center + random_vec(rng, -0.6, 0.6);
    Vec3 nb, nm;
    const Real db = signed_distance(box, x, nb), dm = signed_distance(mesh, x, nm);
    inside += db < 0;
    EXPECT_NEAR(db, dm, 1e-12) << x.transpose();
    if (std::abs(db) > 1e-9) {
      EXPECT_NEAR((nb - nm).norm(), 0, 1e-9) << x.transpose();
    }
    expect_gradient_is_normal(box, x);
  }
  EXPECT_GT(inside, 200);  // the sample reaches deep inside too (the box is 1/6 of its cube)
  EXPECT_LT(inside, 1800);
}

// Ericson's closest point against an independent brute force: the projection onto the plane
// when it lies inside (barycentrics >= 0), else the nearest of the three edges' closest points.
TEST(MeshCollider, ClosestPointOnTriangleMatchesBruteForce) {
  std::mt19937_64 rng(11);
  auto segment = [](const Vec3& p, const Vec3& a, const Vec3& b) {
    const Real t = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), Real(0), Real(1));
    return Vec3(a + t * (b - a));
  };
  for (int trial = 0; trial < 20000; ++trial) {
    const Vec3 a = random_vec(rng, -1, 1), b = random_vec(rng, -1, 1), c = random_vec(rng, -1, 1);
    const Vec3 p = random_vec(rng, -2, 2);
    const Vec3 n = (b - a).cross(c - a);
    if (n.norm() < 1e-3) continue;
    const Vec3 q = p - (p - a).dot(n) / n.squaredNorm() * n;
    const Real u = (c - b).cross(q - b).dot(n), v = (a - c).cross(q - c).dot(n), w = (b - a).cross(q - a).dot(n);
    Vec3 brute;
    if (u >= 0 && v >= 0 && w >= 0) {
      brute = q;
    } else {
      const Vec3 e[3] = {segment(p, a, b), segment(p, b, c), segment(p, c, a)};
      brute = e[0];
      for (const Vec3& s : e)
        if ((p - s).norm() < (p - brute).norm()) brute = s;
    }
    const collision::TrianglePoint cp = collision::closest_point_on_triangle(p, a, b, c);
    EXPECT_NEAR((p - cp.point).norm(), (p - brute).norm(), 1e-12);
    EXPECT_NEAR((cp.point - brute).norm(), 0, 1e-9);
    // The feature is where the point lies.
    using F = collision::TriangleFeature;
    const Vec3 on = cp.feature == F::vertex0  ? a
                    : cp.feature == F::vertex1 ? b
                    : cp.feature == F::vertex2 ? c
                    : cp.feature == F::edge01  ? segment(cp.point, a, b)
                    : cp.feature == F::edge12  ? segment(cp.point, b, c)
                    : cp.feature == F::edge20  ? segment(cp.point, c, a)
                                               : cp.point;
    EXPECT_NEAR((cp.point - on).norm(), 0, 1e-12);
  }
}

// A triangle with no area (corners that coincide, or three on a line: a deforming mesh's face
// can collapse between its files): the nearest of its edges' nearest points, finite, on the
// feature it names (every point of the triangle is on those edges), with finite weights.
TEST(MeshCollider, ClosestPointOnATriangleWithNoAreaIsOnItsEdges) {
  std::mt19937_64 rng(12);
  auto segment = [](const Vec3& p, const Vec3& a, const Vec3& b) {
    const Real l2 = (b - a).squaredNorm();
    const Real t = l2 > 0 ? std::clamp((p - a).dot(b - a) / l2, Real(0), Real(1)) : Real(0);
    return Vec3(a + t * (b - a));
  };
  using F = collision::TriangleFeature;
  int flat = 0;
  for (int trial = 0; trial < 6000; ++trial) {
    const Vec3 u = random_vec(rng, -1, 1), v = random_vec(rng, -1, 1);
    const Real t = std::uniform_real_distribution<Real>(-1.5, 2.5)(rng);
    Vec3 a = u, b = v, c = u + t * (v - u);  // on a line
    switch (trial % 6) {
      case 0: b = a; break;
      case 1: c = a; break;
      case 2: c = b; break;
      case 3: b = a; c = a; break;
      case 4: c = Vec3(a + 0.5 * (b - a)); break;  // the midpoint: exactly on the line
      default: break;
    }
    const Vec3 p = trial % 7 == 0 ? Vec3(a + 0.3 * (b - a)) : random_vec(rng, -2, 2);
    const Vec3 e[3] = {segment(p, a, b), segment(p, b, c), segment(p, c, a)};
    Real brute = std::numeric_limits<Real>::infinity();
    for (const Vec3& q : e) brute = std::min(brute, (p - q).norm());
    const collision::TrianglePoint cp = collision::closest_point_on_triangle(p, a, b, c);
    ASSERT_TRUE(cp.point.allFinite()) << "trial " << trial;
    EXPECT_NEAR((p - cp.point).norm(), brute, 1e-9) << "trial " << trial;
    const Vec3 on = cp.feature == F::vertex0  ? a
                    : cp.feature == F::vertex1 ? b
                    : cp.feature == F::vertex2 ? c
                    : cp.feature == F::edge01  ? segment(cp.point, a, b)
                    : cp.feature == F::edge12  ? segment(cp.point, b, c)
                    : cp.feature == F::edge20  ? segment(cp.point, c, a)
                                               : Vec3(cp.point + Vec3::Constant(1));  // never the face
    EXPECT_NEAR((cp.point - on).norm(), 0, 1e-9) << "trial " << trial;
    // Its barycentric weights (a deforming mesh's surface motion there): finite, summing to 1,
    // and the point again.
    const Vec3 w = collision::barycentric(cp.point, a, b, c);
    ASSERT_TRUE(w.allFinite()) << "trial " << trial;
    EXPECT_NEAR(w.sum(), 1, 1e-12);
    EXPECT_NEAR((w[0] * a + w[1] * b + w[2] * c - cp.point).norm(), 0, 1e-9) << "trial " << trial;
    flat += (b - a).cross(c - a).squaredNorm() == 0;
  }
  EXPECT_GE(flat, 3000);  // half of them exactly without area (the rest within round-off of it)
}

// The hierarchy's nearest query returns exactly the brute-force minimum over all triangles (the
// same closest-point routine, so equal bits), with and without a bound.
TEST(MeshCollider, BvhQueryMatchesBruteForceOnRandomMeshes) {
  std::mt19937_64 rng(17);
  for (int mesh_trial = 0; mesh_trial < 5; ++mesh_trial) {
    const int nt = 50 + 150 * mesh_trial;
    std::vector<Vec3> v;
    std::vector<std::array<Index, 3>> t;
    for (int k = 0; k < nt; ++k) {
      const Vec3 c = random_vec(rng, -1, 1);
      for (int j = 0; j < 3; ++j) v.push_back(c + random_vec(rng, -0.1, 0.1));
      t.push_back({3 * k, 3 * k + 1, 3 * k + 2});
    }
    const ColliderMesh mesh = collision::make_collider_mesh(v, t, "random");
    EXPECT_FALSE(mesh.closed);
    for (int q = 0; q < 400; ++q) {
      const Vec3 x = random_vec(rng, -1.5, 1.5);
      Real brute = std::numeric_limits<Real>::infinity();
      Index arg = -1;
      for (int k = 0; k < nt; ++k) {
        const Real d2 = (x - collision::closest_point_on_triangle(x, v[std::size_t(3 * k)], v[std::size_t(3 * k + 1)],
                                                                  v[std::size_t(3 * k + 2)]).point).squaredNorm();
        if (d2 < brute) { brute = d2; arg = k; }
      }
      const collision::MeshPoint p = collision::nearest_point(mesh, x);
      EXPECT_EQ(p.distance_squared, brute);
      const Real d2 = (x - collision::closest_point_on_triangle(x, v[std::size_t(3 * p.triangle)], v[std::size_t(3 * p.triangle + 1)],
                                                                v[std::size_t(3 * p.triangle + 2)]).point).squaredNorm();
      EXPECT_EQ(d2, brute) << "triangle " << p.triangle << " vs " << arg;
      // A bound below the distance finds nothing; above it, the same point.
      EXPECT_EQ(collision::nearest_point(mesh, x, brute * 0.99).triangle, -1);
      EXPECT_EQ(collision::nearest_point(mesh, x, brute * 1.01 + 1e-300).distance_squared, brute);
    }
  }
}

// The shipped torus (scripts/make_torus.py: R = 0.3, r = 0.12, 32 x 14) against the analytic
// torus d = |(|x_xz| - R, y)| - r. The polygon lies within the chord sagitta of the true surface,
// r (1 - cos(pi/14)) + (R + r)(1 - cos(pi/32)) = 3.0e-3 + 2.0e-3 m, so the two distances differ
// by at most 5.1e-3 m everywhere, deep inside included: the pseudonormal sign is right there.
TEST(MeshCollider, TorusMeshIsSolidAndMatchesTheAnalyticTorus) {
  const SceneDesc scene = parse_scene(R"({"name": "t", "dt": 0.01, "objects": [{"type": "cloth", "resolution": [2, 2], "center": [0, 5, 0]}],
    "colliders": [{"type": "mesh", "file": "torus.obj"}]})", "t.json", TAUT_SOURCE_DIR "/scenes");
  const Model m = build_model(scene);
  const Collider& c = m.colliders[0];
  ASSERT_TRUE(c.mesh->closed);
  const Real R = 0.3, r = 0.12;
  const Real bound = r * (1 - std::cos(std::numbers::pi / 14)) + (R + r) * (1 - std::cos(std::numbers::pi / 32));
  std::mt19937_64 rng(23);
  int inside = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const Vec3 x = random_vec(rng, -0.5, 0.5);
    const Real exact = std::hypot(std::hypot(x.x(), x.z()) - R, x.y()) - r;
    Vec3 n;
    const Real d = signed_distance(c, x, n);
    EXPECT_NEAR(d, exact, bound * 1.02) << x.transpose();
    if (exact < -bound) {
      EXPECT_LT(d, 0);
      ++inside;
    } else if (exact > bound) {
      EXPECT_GT(d, 0);
    }
  }
  EXPECT_GT(inside, 100);
}

// A hinted search (mesh_signed_distance's `hint`, the collide stage's and the solve's start)
// finds what the plain one finds, bit for bit: distance, normal and triangle, on the closed
// torus (any depth) and on an open shell (a torus less a band of faces, from either side), with
// hints near, far, none and out of range, and each at the reach the callers use.
TEST(MeshCollider, HintedSearchFindsWhatThePlainSearchFinds) {
  const SceneDesc scene = parse_scene(R"({"name": "t", "dt": 0.01, "objects": [{"type": "cloth", "resolution": [2, 2], "center": [0, 5, 0]}],
    "colliders": [{"type": "mesh", "file": "torus.obj"}]})", "t.json", TAUT_SOURCE_DIR "/scenes");
  const Model m = build_model(scene);
  const ColliderMesh& closed = *m.colliders[0].mesh;
  auto faces = closed.triangles;
  faces.erase(faces.begin() + 40, faces.begin() + 100);
  const ColliderMesh open = collision::make_collider_mesh(closed.vertices, faces, "open torus");
  ASSERT_TRUE(closed.closed);
  ASSERT_FALSE(open.closed);
  std::mt19937_64 rng(29);
  int found_by_hint = 0;
  for (const ColliderMesh* mesh : {&closed, &open}) {
    const Index nt = Index(mesh->triangles.size());
    std::uniform_int_distribution<Index> any(0, nt - 1);
    for (int trial = 0; trial < 2000; ++trial) {
      const Vec3 x = random_vec(rng, -0.5, 0.5), side = x + random_vec(rng, -0.05, 0.05);
      for (const Real reach : {Real(0.005), Real(0.05), std::numeric_limits<Real>::infinity()}) {
        Vec3 n0;
        const Real d0 = collision::mesh_signed_distance(*mesh, x, &side, reach, n0);
        Index plain = -1;  // the plain search's triangle: its own hint, kept by a plain start
        Vec3 nt0;
        const Real dp = collision::mesh_signed_distance(*mesh, x, &side, reach, nt0, &plain);
        ASSERT_EQ(dp, d0);
        for (Index hint : {Index(-1), plain, any(rng), any(rng), nt + 5}) {
          Index h = hint;
          Vec3 n;
          const Real d = collision::mesh_signed_distance(*mesh, x, &side, reach, n, &h);
          ASSERT_EQ(d, d0) << "hint " << hint << " reach " << reach;
          if (std::isfinite(d0)) {
            ASSERT_EQ(n, n0) << "hint " << hint;
            ASSERT_EQ(h, plain) << "hint " << hint;
            found_by_hint += hint >= 0 && hint < nt && hint != plain;
          }
        }
      }
    }
  }
  EXPECT_GT(found_by_hint, 1000);  // the hints were mostly other triangles than the nearest
}

// Contact::clearance and collision::clear_of, the solve's test before a collider search: the
// collide stage stores the signed distance at y the solve would measure (the shapes, a closed
// mesh, a collider on a motion: in its end pose) and -infinity for an open shell; wherever
// clear_of holds at x, project_contact changes nothing, up to the certificate's own edge
// (|x - y| just inside clearance - margin). Positions all around each collider, moved from y
// by up to 3 cm (the margin is 1 cm).
TEST(Colliders, AContactClearOfItsColliderNeedsNoProjection) {
  const auto open_path = std::filesystem::temp_directory_path() / "taut_test_open_square.obj";
  {
    std::ofstream f(open_path);
    f << "v -0.5 -0.1 -0.5\nv 0.5 -0.1 -0.5\nv 0.5 -0.1 0.5\nv -0.5 -0.1 0.5\nf 1 3 2\nf 1 4 3\n";
  }
  const SceneDesc scene = parse_scene(R"({"name": "t", "dt": 0.01, "objects": [{"type": "cloth", "resolution": [60, 60], "center": [0, 5, 0]}],
    "colliders": [{"type": "mesh", "file": "torus.obj", "margin": 0.01},
                  {"type": "mesh", "file": ")" + open_path.string() + R"(", "margin": 0.01},
                  {"type": "plane", "point": [0, -0.3, 0], "normal": [0, 1, 0], "margin": 0.01},
                  {"type": "sphere", "center": [0.3, 0.25, 0], "radius": 0.1, "margin": 0.01,
                   "motion": [{"time": 0, "translate": [0, 0, 0]}, {"time": 1, "translate": [-0.4, 0, 0.2], "rotate": [0, 90, 0]}]},
                  {"type": "capsule", "a": [-0.4, 0.2, -0.3], "b": [0.2, 0.3, 0.4], "radius": 0.05, "margin": 0.01},
                  {"type": "box", "center": [0, 0.35, -0.3], "size": [0.2, 0.1, 0.3], "rotate": [20, 30, 40], "margin": 0.01,
                   "motion": [{"time": 0, "rotate": [0, 0, 0]}, {"time": 1, "translate": [0.1, 0, 0], "rotate": [0, 45, 0]}]}]})",
                                      "t.json", TAUT_SOURCE_DIR "/scenes");
  const Model m = build_model(scene);
  ASSERT_TRUE(m.colliders[0].mesh->closed);
  ASSERT_FALSE(m.colliders[1].mesh->closed);
  const std::size_t n = m.particle_count();
  std::mt19937_64 rng(31);
  std::vector<Vec3> start(n), predicted(n);
  for (std::size_t i = 0; i < n; ++i) {
    start[i] = random_vec(rng, -0.5, 0.5);
    predicted[i] = start[i] + random_vec(rng, -0.01, 0.01);
  }
  const Real t_end = 0.5, h = 0.01;
  std::vector<ColliderPose> poses;
  std::vector<Contact> contacts;
  collision::collide(m, start, predicted, t_end, h, poses, contacts);
  ASSERT_GT(contacts.size(), n / 4);
  int clear = 0, projected = 0, at_edge = 0;
  std::array<int, 6> listed{};
  std::uniform_real_distribution<Real> unit(-1, 1), reach(0, 0.03);
  for (const Contact& c : contacts) {
    const Collider& col = m.colliders[c.collider];
    const ColliderPose& pose = poses[c.collider];
    const std::size_t i = std::size_t(c.particle);
    ++listed[c.collider];
    if (c.collider == 1) {
      EXPECT_EQ(c.clearance, -std::numeric_limits<Real>::infinity());  // an open shell: never skipped
      continue;
    }
    const Vec3 y = pose.moving ? collision::to_defined_pose(col, pose.rotation, pose.translation, predicted[i]) : predicted[i];
    Vec3 normal;
    EXPECT_NEAR(c.clearance, signed_distance(col, y, normal), 1e-15) << "collider " << c.collider;
    for (int trial = 0; trial < 20; ++trial) {
      const Vec3 u = Vec3(unit(rng), unit(rng), unit(rng)).normalized();
      // Half the trials on the certificate's own edge (where that lies beyond its round-off),
      // the others anywhere within 3 cm.
      const bool edge = trial % 2 == 0 && c.clearance > col.margin + 1e-3;
      const Vec3 x = predicted[i] + u * (edge ? (c.clearance - col.margin) * (1 - 1e-6) : reach(rng));
      Vec3 p = x;
      Index hint = c.triangle;
      const Vec3 dx = collision::project_contact(col, pose, p, start[i], &hint);
      if (collision::clear_of(col, c, x, predicted[i])) {
        ++clear;
        at_edge += edge;
        EXPECT_EQ(dx, Vec3::Zero()) << "collider " << c.collider << " at " << x.transpose();
      } else {
        EXPECT_FALSE(edge) << "collider " << c.collider;
        projected += dx != Vec3::Zero();
      }
    }
  }
  for (int k = 0; k < 6; ++k) EXPECT_GT(listed[std::size_t(k)], 20) << "collider " << k;
  EXPECT_GT(clear, 5000);
  EXPECT_GT(at_edge, 2000);
  EXPECT_GT(projected, 2000);
  std::filesystem::remove(open_path);
}

// StepData::collider_clearance (collision::collide): a closed rigid mesh's distance at the
// particle's last search bounds its distance at the next substep (1-Lipschitz), so a particle
// still provably beyond the reach is no candidate without a search. The lists with and without
// the bounds (and with them on two threads) are the same, contact for contact, over 30 substeps
// of particles wandering around a static torus, one on a motion, an open shell and a sphere;
// and the far particles' searches are skipped. So are they with the last substep's nearby
// triangles kept where they still cover y (`previous`: searched among them alone), bit for bit
// (every search takes the lowest-numbered of equally near triangles), and those kept hold the
// nearest triangle of points around their centre (brute force).
TEST(Colliders, ClearanceBoundsLeaveTheCandidatesAsTheSearchFindsThem) {
  const auto open_path = std::filesystem::temp_directory_path() / "taut_test_open_square_2.obj";
  {
    std::ofstream f(open_path);
    f << "v -0.5 -0.1 -0.5\nv 0.5 -0.1 -0.5\nv 0.5 -0.1 0.5\nv -0.5 -0.1 0.5\nf 1 3 2\nf 1 4 3\n";
  }
  const SceneDesc scene = parse_scene(R"({"name": "t", "dt": 0.01, "objects": [{"type": "cloth", "resolution": [50, 50], "center": [0, 5, 0]}],
    "colliders": [{"type": "mesh", "file": "torus.obj", "margin": 0.01},
                  {"type": "mesh", "file": "torus.obj", "margin": 0.005, "translate": [0.2, 0.1, 0],
                   "motion": [{"time": 0, "translate": [0, 0, 0]}, {"time": 0.3, "translate": [-0.3, 0.1, 0.2], "rotate": [30, 90, 0]}]},
                  {"type": "mesh", "file": ")" + open_path.string() + R"(", "margin": 0.01},
                  {"type": "sphere", "center": [0.3, 0.25, 0], "radius": 0.1, "margin": 0.01}]})",
                                      "t.json", TAUT_SOURCE_DIR "/scenes");
  const Model m = build_model(scene);
  const std::size_t n = m.particle_count(), nc = m.colliders.size();
  std::mt19937_64 rng(37);
  std::vector<Vec3> x(n), v(n);
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = random_vec(rng, -0.6, 0.6);
    v[i] = random_vec(rng, -0.002, 0.002);
  }
  const Real h = 0.01;
  std::vector<ColliderPose> poses_a, poses_b, poses_c;
  std::vector<Contact> a, b, c;
  std::vector<std::vector<Contact>> parts;
  std::vector<Index> near_a, near_b, near_c;
  std::vector<ClearanceBound> bounds, bounds_threaded;
  std::vector<Index> nearby_a, nearby_c;
  std::vector<std::vector<Index>> nearby_parts;
  std::vector<Contact> previous_a, previous_c;
  std::vector<Index> previous_nearby_a, previous_nearby_c;
  std::size_t skipped = 0, rigid = 0, with_nearby = 0, kept = 0;
  for (int step = 0; step < 30; ++step) {
    std::vector<Vec3> y(n);
    for (std::size_t i = 0; i < n; ++i) {
      v[i] += random_vec(rng, -0.0005, 0.0005);
      y[i] = x[i] + v[i];
    }
    const Real t_end = (step + 1) * h;
    a.swap(previous_a);
    nearby_a.swap(previous_nearby_a);
    c.swap(previous_c);
    nearby_c.swap(previous_nearby_c);
    collision::collide(m, x, y, t_end, h, poses_a, a, 0, 1, nullptr, &near_a, &bounds, &nearby_a, nullptr, &previous_a,
                       &previous_nearby_a);
    collision::collide(m, x, y, t_end, h, poses_b, b, 0, 1, nullptr, &near_b);
    collision::collide(m, x, y, t_end, h, poses_c, c, 0, 2, &parts, &near_c, &bounds_threaded, &nearby_c, &nearby_parts,
                       &previous_c, &previous_nearby_c);
    ASSERT_EQ(a.size(), b.size()) << "substep " << step;
    ASSERT_EQ(c.size(), b.size()) << "substep " << step;
    for (std::size_t k = 0; k < b.size(); ++k)
      for (const std::vector<Contact>* other : {&a, &c}) {
        const Contact& p = (*other)[k];
        ASSERT_EQ(p.particle, b[k].particle);
        ASSERT_EQ(p.collider, b[k].collider);
        ASSERT_EQ(p.triangle, b[k].triangle);
        ASSERT_EQ(p.clearance, b[k].clearance);
      }
    // The nearby triangles on one thread and on two alike (the parts' joined in order).
    for (std::size_t k = 0; k < a.size(); ++k) {
      ASSERT_EQ(a[k].nearby_count, c[k].nearby_count);
      ASSERT_EQ(a[k].nearby_center, c[k].nearby_center);
      for (std::uint32_t q = 0; q < a[k].nearby_count; ++q)
        ASSERT_EQ(nearby_a[a[k].nearby_first + q], nearby_c[c[k].nearby_first + q]);
      with_nearby += a[k].nearby_count > 0;
      if (a[k].nearby_count == 0) continue;
          // Around the centre (kept from an earlier substep or not), within the reach: the nearest
      // triangle by brute force is among the contact's.
      const std::size_t i = std::size_t(a[k].particle), col = a[k].collider;
      const Vec3 at = col == 0 ? y[i] : collision::to_defined_pose(m.colliders[col], poses_a[col].rotation, poses_a[col].translation, y[i]);
      kept += a[k].nearby_center != at;
      const collision::NearbyTriangles near = collision::nearby_of(m.colliders[col], a[k], nearby_a);
      ASSERT_TRUE(near.covers(at));
      if (k % 8 != 0) continue;  // brute force for every eighth
      const ColliderMesh& mesh = *m.colliders[col].mesh;
      const Vec3 probe = near.center + random_vec(rng, -1, 1).normalized() * near.reach * 0.999;
      Real best = std::numeric_limits<Real>::infinity();
      Index nearest = -1;
      for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
        const auto& tri = mesh.triangles[t];
        const Real d2 = (probe - collision::closest_point_on_triangle(probe, mesh.vertices[std::size_t(tri[0])], mesh.vertices[std::size_t(tri[1])],
                                                                      mesh.vertices[std::size_t(tri[2])]).point).squaredNorm();
        if (d2 < best) {
          best = d2;
          nearest = Index(t);
        }
      }
      ASSERT_NE(std::find(near.triangles, near.triangles + near.count, nearest), near.triangles + near.count)
          << "substep " << step << " contact " << k;
    }
    // A bound left where an earlier substep put it: that particle's search was skipped.
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t k = 0; k < 2; ++k) {
        const ClearanceBound& q = bounds[i * nc + k];
        ++rigid;
        const Vec3 at = k == 0 ? y[i] : collision::to_defined_pose(m.colliders[k], poses_a[k].rotation, poses_a[k].translation, y[i]);
        skipped += step > 0 && q.at != at;
      }
    for (std::size_t k = 2; k < nc; ++k) EXPECT_EQ(bounds[k].clearance, -std::numeric_limits<Real>::infinity());
    x = y;
  }
  EXPECT_GT(skipped, rigid / 8);  // the particles far from both tori
  EXPECT_GT(with_nearby, 1000u);
  EXPECT_GT(kept, with_nearby / 8);  // the last substep's triangles kept, searched alone
  std::filesystem::remove(open_path);
}

// A contact's nearby triangles (collision::nearby_triangles, NearbyTriangles): those within r of
// y are the brute-force set, and with r = |d(y)| + 2 rho they hold the nearest triangle of every
// x within rho of y, so the search among them finds the plain search's distance and normal (to
// rounding: a tie between two triangles on their shared edge may go to either), on the closed
// torus (any depth) and on an open shell from either side; beyond rho it is the plain search.
// A search gathering them (NearbyGather) finds the plain search's point and the same set.
TEST(MeshCollider, NearbyTrianglesHoldTheNearestWithinTheirReach) {
  const SceneDesc scene = parse_scene(R"({"name": "t", "dt": 0.01, "objects": [{"type": "cloth", "resolution": [2, 2], "center": [0, 5, 0]}],
    "colliders": [{"type": "mesh", "file": "torus.obj"}]})", "t.json", TAUT_SOURCE_DIR "/scenes");
  const Model m = build_model(scene);
  const ColliderMesh& closed = *m.colliders[0].mesh;
  auto faces = closed.triangles;
  faces.erase(faces.begin() + 40, faces.begin() + 100);
  const ColliderMesh open = collision::make_collider_mesh(closed.vertices, faces, "open torus");
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<Real> unit(-1, 1), fraction(0, 1);
  int covered = 0, sets = 0, too_many = 0;
  std::size_t held = 0;
  for (const ColliderMesh* mesh : {&closed, &open}) {
    for (int trial = 0; trial < 1500; ++trial) {
      const Vec3 y = random_vec(rng, -0.5, 0.5), side = y + random_vec(rng, -0.02, 0.02);
      Vec3 n;
      const Real dy = collision::mesh_signed_distance(*mesh, y, &side, std::numeric_limits<Real>::infinity(), n);
      const Real u = std::abs(dy);
      const Real rho = 0.0005 + 0.01 * fraction(rng);
      // The same search gathering them on its way (NearbyGather, the collide stage's): the same
      // distance and normal, and the triangles within nearby_radius, as brute force finds them.
      {
        std::vector<Index> gathered;
        collision::NearbyGather gather{2 * rho, &gathered};
        Vec3 ng;
        Index hint = -1;
        ASSERT_EQ(collision::mesh_signed_distance(*mesh, y, &side, std::numeric_limits<Real>::infinity(), ng, &hint,
                                                  nullptr, &gather), dy);
        ASSERT_EQ(ng, n);
        if (!gather.gathered) {  // more met on the way than its stack keeps (deep inside, a wide rho)
          ASSERT_TRUE(gathered.empty());
          ++too_many;
        }
        const Real radius = collision::nearby_radius(u, 2 * rho, y);
        std::vector<Index> brute;
        for (Index t = 0; t < Index(mesh->triangles.size()); ++t) {
          const auto& f = mesh->triangles[std::size_t(t)];
          const Vec3 p = collision::closest_point_on_triangle(y, mesh->vertices[std::size_t(f[0])], mesh->vertices[std::size_t(f[1])],
                                                              mesh->vertices[std::size_t(f[2])]).point;
          if ((y - p).squaredNorm() <= radius * radius) brute.push_back(t);
        }
        if (gather.gathered) {
          std::sort(gathered.begin(), gathered.end());
          ASSERT_EQ(gathered, brute);
        }
      }
      std::vector<Index> near_y;
      collision::nearby_triangles(*mesh, y, u + 2 * rho, near_y);
      // The brute-force set.
      std::vector<Index> brute;
      for (Index t = 0; t < Index(mesh->triangles.size()); ++t) {
        const auto& f = mesh->triangles[std::size_t(t)];
        const Vec3 p = collision::closest_point_on_triangle(y, mesh->vertices[std::size_t(f[0])], mesh->vertices[std::size_t(f[1])],
                                                            mesh->vertices[std::size_t(f[2])]).point;
        if ((y - p).norm() <= u + 2 * rho) brute.push_back(t);
      }
      std::vector<Index> sorted = near_y;
      std::sort(sorted.begin(), sorted.end());
      ASSERT_EQ(sorted, brute);
      ASSERT_FALSE(near_y.empty());
      ++sets;
      held += near_y.size();
      const collision::NearbyTriangles near{near_y.data(), std::uint32_t(near_y.size()), y, rho};
      for (int k = 0; k < 10; ++k) {
        const Vec3 dir = Vec3(unit(rng), unit(rng), unit(rng)).normalized();
        const Vec3 x = y + dir * (rho * 1.5 * fraction(rng));
        for (const Real reach : {Real(0.005), std::numeric_limits<Real>::infinity()}) {
          Vec3 n0, n1;
          const Real d0 = collision::mesh_signed_distance(*mesh, x, &side, reach, n0);
          const Real d1 = collision::mesh_signed_distance(*mesh, x, &side, reach, n1, nullptr, &near);
          if (!std::isfinite(d0)) {
            ASSERT_EQ(d1, d0);
            continue;
          }
          covered += near.covers(x);
          ASSERT_NEAR(d1, d0, 1e-15) << "at " << x.transpose();
          ASSERT_NEAR((n1 - n0).norm(), 0, 1e-9) << "at " << x.transpose();
        }
      }
    }
  }
  EXPECT_GT(covered, 10000);
  EXPECT_LT(double(held) / sets, 40);  // a handful of triangles, not the mesh
  EXPECT_LT(too_many, sets / 4);
}

// A closed mesh given inside out is turned outward; removing a face makes it an open shell.
TEST(MeshCollider, OrientationAndOpenShells) {
  std::vector<Vec3> v = {{-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1}, {-1, -1, 1}, {1, -1, 1}, {1, 1, 1}, {-1, 1, 1}};
  std::vector<std::array<Index, 3>> t = {{0, 3, 2}, {0, 2, 1}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                                         {2, 3, 7}, {2, 7, 6}, {1, 2, 6}, {1, 6, 5}, {0, 4, 7}, {0, 7, 3}};
  auto inverted = t;
  for (auto& f : inverted) std::swap(f[1], f[2]);
  Vec3 n;
  for (const auto& faces : {t, inverted}) {
    const ColliderMesh m = collision::make_collider_mesh(v, faces, "cube");
    EXPECT_TRUE(m.closed);
    EXPECT_NEAR(collision::mesh_signed_distance(m, Vec3(0.2, 0.1, 0), nullptr, std::numeric_limits<Real>::infinity(), n), -0.8, 1e-15);
    EXPECT_NEAR((n - Vec3(1, 0, 0)).norm(), 0, 1e-15);
  }
  auto open = t;
  open.pop_back();
  const ColliderMesh m = collision::make_collider_mesh(v, open, "cube");
  EXPECT_FALSE(m.closed);
  // Open: the side the particle came from is outside. From inside the box, a point near the top
  // face is 0.1 below it, outward pointing down; from above, it has crossed: -0.1, pointing up.
  const Vec3 x(0, 0.9, 0), below(0, 0.5, 0), above(0, 1.5, 0);
  EXPECT_NEAR(collision::mesh_signed_distance(m, x, &below, 1, n), 0.1, 1e-15);
  EXPECT_NEAR((n - Vec3(0, -1, 0)).norm(), 0, 1e-15);
  EXPECT_NEAR(collision::mesh_signed_distance(m, x, &above, 1, n), -0.1, 1e-15);
  EXPECT_NEAR((n - Vec3(0, 1, 0)).norm(), 0, 1e-15);
}

// An unwelded export (every face with its own three corners, as STL conversions write) of a
// closed cube is a solid collider: its corners at the same position are joined (in every file
// of a sequence). Two cubes that touch along an edge, each closed as read, are kept as read
// (joined, that edge would have four faces); a sequence whose copies of a corner part in a later
// file is not joined (an open shell).
TEST(MeshCollider, AnUnweldedClosedSurfaceIsSolid) {
  const std::string dir = ::testing::TempDir() + "/taut_unwelded";
  std::filesystem::create_directories(dir);
  const std::vector<Vec3> v = {{-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1}, {-1, -1, 1}, {1, -1, 1}, {1, 1, 1}, {-1, 1, 1}};
  const std::vector<std::array<int, 3>> t = {{0, 3, 2}, {0, 2, 1}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                                             {2, 3, 7}, {2, 7, 6}, {1, 2, 6}, {1, 6, 5}, {0, 4, 7}, {0, 7, 3}};
  // Every face its own corners, those of `moved` (a face's corner) shifted by `shift`.
  auto write = [&](const std::string& name, const Vec3& offset, int moved, const Vec3& shift) {
    std::ofstream f(dir + "/" + name);
    int k = 0;
    for (const auto& face : t)
      for (int c : face) {
        const Vec3 p = v[std::size_t(c)] + offset + (k++ == moved ? shift : Vec3::Zero());
        f << "v " << p[0] << " " << p[1] << " " << p[2] << "\n";
      }
    for (int q = 0; q < 12; ++q) f << "f " << 3 * q + 1 << " " << 3 * q + 2 << " " << 3 * q + 3 << "\n";
  };
  auto collider = [&](const std::string& key) {
    const SceneDesc scene = parse_scene(R"({"name": "t", "objects": [{"type": "cloth", "center": [0, 5, 0]}],
      "colliders": [{"type": "mesh", )" + key + R"(}]})", "t.json", dir);
    const Model m = build_model(scene);
    return *m.colliders[0].mesh;
  };
  write("cube.obj", Vec3::Zero(), -1, Vec3::Zero());
  {
    const ColliderMesh m = collider(R"("file": "cube.obj")");
    EXPECT_TRUE(m.closed);
    Vec3 n;
    EXPECT_NEAR(collision::mesh_signed_distance(m, Vec3(0.2, 0.1, 0), nullptr, 1e9, n), -0.8, 1e-15);
    EXPECT_NEAR((n - Vec3(1, 0, 0)).norm(), 0, 1e-15);
  }
  // Two cubes touching along an edge, written as one file of their own corners each (welded
  // within each cube: the corners of a cube are shared by its faces).
  {
    std::ofstream f(dir + "/two.obj");
    for (const Vec3& offset : {Vec3(0, 0, 0), Vec3(2, 2, 0)})
      for (const Vec3& p : v) f << "v " << (p + offset)[0] << " " << (p + offset)[1] << " " << (p + offset)[2] << "\n";
    for (int cube = 0; cube < 2; ++cube)
      for (const auto& face : t) f << "f " << face[0] + 1 + 8 * cube << " " << face[1] + 1 + 8 * cube << " " << face[2] + 1 + 8 * cube << "\n";
  }
  EXPECT_TRUE(collider(R"("file": "two.obj")").closed);
  // A sequence: joined where the copies coincide in every file, not where one parts.
  write("seq_0.obj", Vec3::Zero(), -1, Vec3::Zero());
  write("seq_1.obj", Vec3(0, 0.5, 0), -1, Vec3::Zero());
  EXPECT_TRUE(collider(R"("sequence": "seq_%d.obj", "fps": 10)").closed);
  write("part_0.obj", Vec3::Zero(), -1, Vec3::Zero());
  write("part_1.obj", Vec3::Zero(), 4, Vec3(0, 0, 0.1));  // one copy of a corner moves alone
  EXPECT_FALSE(collider(R"("sequence": "part_%d.obj", "fps": 10)").closed);
  std::filesystem::remove_all(dir);
}

// Zero-area faces, as exports write them (a corner on the opposite edge of its face: a cap; two
// corners at one point: a needle), are re-triangulated away (without_zero_area): a closed cube
// with a cap along one edge and a needle at one corner is still solid, and its signed distance
// and normal are the box collider's (closed form) everywhere, near the cap's corner too, where
// the sign rests on that corner's pseudonormal seeing the face beyond the edge.
TEST(MeshCollider, ZeroAreaFacesLeaveTheSurfaceTheyLieOn) {
  const std::string dir = ::testing::TempDir() + "/taut_zero_area";
  std::filesystem::create_directories(dir);
  std::vector<Vec3> v = {{-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1}, {-1, -1, 1}, {1, -1, 1}, {1, 1, 1}, {-1, 1, 1}};
  std::vector<std::array<int, 3>> t = {{0, 3, 2}, {0, 2, 1}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                                       {2, 3, 7}, {2, 7, 6}, {1, 2, 6}, {1, 6, 5}, {0, 4, 7}, {0, 7, 3}};
  // The cap: corner 8 halfway along the edge (0, 1); the face (0, 1, 5) split there, and (0, 1, 8).
  v.push_back({0, -1, -1});
  t[4] = {0, 8, 5};
  t.push_back({8, 1, 5});
  t.push_back({0, 1, 8});
  // The needle: corner 9 on corner 6, two of 6's faces moved to it, and the two faces (4, 6, 9),
  // (2, 9, 6) closing the cut.
  v.push_back({1, 1, 1});
  t[3] = {4, 9, 7};
  t[7] = {2, 7, 9};
  t.push_back({4, 6, 9});
  t.push_back({2, 9, 6});
  auto write = [&](const std::string& name, const std::vector<Vec3>& x) {
    std::ofstream f(dir + "/" + name);
    f.precision(17);
    for (const Vec3& p : x) f << "v " << p[0] << " " << p[1] << " " << p[2] << "\n";
    for (const auto& face : t) f << "f " << face[0] + 1 << " " << face[1] + 1 << " " << face[2] + 1 << "\n";
  };
  auto model = [&](const std::string& key) {
    return build_model(parse_scene(R"({"name": "t", "objects": [{"type": "cloth", "center": [0, 5, 0]}],
      "colliders": [{"type": "box", "center": [0.3, -0.2, 0.1], "size": [2, 2, 2], "rotate": [20, -30, 40]},
                    {"type": "mesh", "translate": [0.3, -0.2, 0.1], "rotate": [20, -30, 40], )" + key + R"(}]})", "t.json", dir));
  };
  write("cube.obj", v);
  const Model m = model(R"("file": "cube.obj")");
  const Collider& box = m.colliders[0];
  const ColliderMesh& mesh = *m.colliders[1].mesh;
  ASSERT_TRUE(mesh.closed);
  EXPECT_EQ(mesh.triangles.size(), 14u);  // the cap's face split in two, the needle's two gone
  Real area = 0;
  for (const auto& f : mesh.triangles) {
    const Vec3 n = (mesh.vertices[std::size_t(f[1])] - mesh.vertices[std::size_t(f[0])])
                       .cross(mesh.vertices[std::size_t(f[2])] - mesh.vertices[std::size_t(f[0])]);
    EXPECT_GT(n.norm(), 0.5);  // every face a half of a 2 x 2 square or a quarter
    area += n.norm() / 2;
  }
  EXPECT_NEAR(area, 24, 1e-12);
  std::mt19937_64 rng(11);
  const Vec3 cap = box.center + box.rotation * Vec3(0, -1, -1), needle = box.center + box.rotation * Vec3(1, 1, 1);
  int inside = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const Vec3 x = trial % 3 == 0 ? cap + random_vec(rng, -0.05, 0.05)
                   : trial % 3 == 1 ? needle + random_vec(rng, -0.05, 0.05)
                                    : box.center + random_vec(rng, -1.3, 1.3);
    Vec3 nb, nm;
    const Real db = signed_distance(box, x, nb), dm = signed_distance(m.colliders[1], x, nm);
    inside += db < 0;
    EXPECT_NEAR(db, dm, 1e-12) << x.transpose();
    if (std::abs(db) > 1e-9) {
      EXPECT_NEAR((nb - nm).norm(), 0, 1e-9) << x.transpose();
    }
  }
  EXPECT_GT(inside, 600);
  EXPECT_LT(inside, 2400);
  // A sequence whose faces keep zero area in every file is repaired alike.
  std::vector<Vec3> later = v;
  for (Vec3& p : later) p *= 1.5;
  write("grow_0.obj", v);
  write("grow_1.obj", later);
  EXPECT_TRUE(model(R"("sequence": "grow_%d.obj", "fps": 10)").colliders[1].mesh->closed);
  // The cap's corner off its edge in the second file: its face has area there, so the first
  // file's zero area is an error at the face's line (face 13: line 10 vertices + 14).
  later[8] += Vec3(0, -0.2, 0);
  write("part_1.obj", later);
  write("part_0.obj", v);
  try {
    model(R"("sequence": "part_%d.obj", "fps": 10)");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("part_0.obj:24"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not in every file"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

// An open shell of no thickness (the default margin 0): a particle projected onto it would rest
// on it with its side lost to round-off and fall through at the next substep (it did: a cloth
// on an open square, or over the open Utah teapot, went through within a frame of landing). The
// shell is at least 1e-6 of its bounding box's diagonal thick, so the cloth rests on it, on the
// side it came from, under every solver that takes colliders, and one below stays below.
TEST(MeshCollider, AClothRestsOnAnOpenShellOfNoThickness) {
  const std::string dir = ::testing::TempDir() + "/taut_open_square";
  std::filesystem::create_directories(dir);
  {
    std::ofstream f(dir + "/square.obj");
    f << "v 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\nf 1 2 3\nf 1 3 4\n";
  }
  for (const Real from : {0.3, -0.3}) {
    for (const std::string solver : {"pbd", "xpbd", "newton", "vbd"}) {
      const SceneDesc scene = parse_scene(R"({"name": "t", "dt": 0.01, "frames": 80, "gravity": [0, )" +
                                              std::to_string(from > 0 ? -9.81 : 9.81) + R"(, 0],
        "solver": {"name": ")" + solver + R"("},
        "objects": [{"type": "cloth", "size": [0.1, 0.1], "resolution": [3, 3], "center": [0.5, )" + std::to_string(from) +
                                              R"(, 0.5], "normal": [0, 1, 0], "material": {"young": 1e4, "thickness": 0.001}}],
        "colliders": [{"type": "mesh", "file": "square.obj"}]})",
                                          "t.json", dir);
      const Model m = build_model(scene);
      const Real floor = 1e-6 * std::sqrt(2.0);  // the square's box: 1 x 0 x 1
      EXPECT_NEAR(m.colliders[0].margin, floor, 1e-15);
      const State s = test::simulate(scene);
      for (const Vec3& x : s.position) {
        // Resting on its side of the shell: within the floor's thickness and the solvers'
        // barrier reach (1e-3 of the scene's diagonal) of it, never across.
        EXPECT_GT(x.y() * from, 0) << solver << " from " << from << ": " << x.transpose();
        EXPECT_LT(std::abs(x.y()), 2e-3) << solver << " from " << from << ": " << x.transpose();
      }
    }
  }
  std::filesystem::remove_all(dir);
}

// A single particle (a 2 x 2 cloth of four, moving rigidly: its springs stay at rest length)
// on an incline of angle theta with mu_s = mu_k = mu. Each substep the prediction sinks it by
// h^2 g cos(theta) and slides it by h v + h^2 g sin(theta); the contact removes the sinking
// (depth) and at most mu * depth of the slide (Macklin et al. 2014, eq. 24). So it sticks
// exactly when tan(theta) < mu, whatever h, and otherwise gains h g (sin - mu cos) of speed per
// substep: a = g (sin - mu cos). Positions follow symplectic Euler, s_n = a h^2 n (n + 1) / 2,
// which is a t^2 / 2 + a h t / 2: the tolerance against the closed form is that O(h) term.
Real slide_distance(const std::string& collider, Real theta, Real mu, Real seconds, int substeps, Vec3 down_slope) {
  const Vec3 n(-std::sin(theta), std::cos(theta), 0);
  const std::string json = R"({"name": "incline", "dt": 0.01, "frames": )" + std::to_string(int(std::lround(seconds / 0.01))) +
                           R"(, "gravity": [0, -9.81, 0], "solver": {"name": "xpbd", "iterations": 4, "substeps": )" +
                           std::to_string(substeps) + R"(},
    "objects": [{"type": "cloth", "size": [0.02, 0.02], "resolution": [2, 2], "center": [0, 0, 0],
                 "normal": [)" + std::to_string(n.x()) + ", " + std::to_string(n.y()) + R"(, 0],
                 "material": {"density": 0.1, "stretch_compliance": 0}, "bending": "none"}],
    "colliders": [)" + collider + R"(]})";
  SceneDesc scene = test::scene_from_json(json);
  scene.colliders[0].friction = scene.colliders[0].static_friction = mu;
  const Model model = build_model(scene);
  Vec3 c0 = Vec3::Zero();
  for (const Vec3& x : model.rest_position) c0 += x / Real(model.particle_count());
  const State s = test::simulate(scene);
  Vec3 c1 = Vec3::Zero();
  for (const Vec3& x : s.position) c1 += x / Real(s.position.size());
  return (c1 - c0).dot(down_slope);
}

TEST(Friction, InclinedPlaneAndRotatedBoxStickBelowTanThetaAndSlideWithTheClosedForm) {
  const Real g = 9.81;
  for (const Real theta_deg : {20.0, 35.0}) {
    const Real theta = theta_deg * std::numbers::pi / 180;
    // Down the slope (the incline rises towards +x).
    const Vec3 down(-std::cos(theta), -std::sin(theta), 0);
    const Vec3 n(-std::sin(theta), std::cos(theta), 0);
    char plane[200], box[200];
    std::snprintf(plane, sizeof plane, R"({"type": "plane", "point": [0, 0, 0], "normal": [%.17g, %.17g, 0]})", n.x(), n.y());
    // The box's top face (local +y, half height 0.5) through the origin, rotated by theta about z.
    std::snprintf(box, sizeof box, R"({"type": "box", "center": [%.17g, %.17g, 0], "size": [4, 1, 4], "rotate": [0, 0, %.17g]})",
                  -0.5 * n.x(), -0.5 * n.y(), theta_deg);
    for (const char* collider : {plane, box}) {
      const Real tan_theta = std::tan(theta);
      // Stick: mu just above tan(theta).
      EXPECT_NEAR(slide_distance(collider, theta, tan_theta * 1.05, 0.5, 4, down), 0, 1e-9) << collider;
      // Slide: mu below tan(theta).
      const Real mu = 0.5 * tan_theta, T = 0.5, h = 0.01 / 4;
      const Real a = g * (std::sin(theta) - mu * std::cos(theta));
      const Real s = slide_distance(collider, theta, mu, T, 4, down);
      EXPECT_NEAR(s, a * T * T / 2, a * h * T / 2 * 1.01 + 1e-9) << collider << " theta " << theta_deg;
      EXPECT_NEAR(s, a * T * T / 2 + a * h * T / 2, 1e-6) << collider;  // the discrete s_n itself
    }
  }
}

// A particle at rest on a floor that starts moving sideways at speed v (a key at t = 0 and one
// at t = 10 s) is dragged by kinetic friction at a = mu g (the depth per substep is h^2 g, the
// tangential correction mu h^2 g) until it moves with the floor at t* = v / (mu g), then sticks
// (mu_s >= mu_k) and is carried: x(T) = v T - v^2 / (2 mu g) for T > t*. Discretisation: the
// switch to sticking lands within one substep, an error below v h.
TEST(MovingColliders, AFloorMovingSidewaysCarriesAParticleByFriction) {
  const Real v = 0.5, mu = 0.4, g = 9.81, T = 1.0, h = 0.01 / 4;
  const std::string json = R"({"name": "floor", "dt": 0.01, "frames": 100, "gravity": [0, -9.81, 0],
    "solver": {"name": "xpbd", "iterations": 4, "substeps": 4},
    "objects": [{"type": "cloth", "size": [0.02, 0.02], "resolution": [2, 2], "center": [0, 0, 0], "normal": [0, 1, 0],
                 "material": {"density": 0.1, "stretch_compliance": 0}, "bending": "none"}],
    "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "friction": 0.4,
                   "motion": [{"time": 0, "translate": [0, 0, 0]}, {"time": 10, "translate": [5, 0, 0]}]}]})";
  const SceneDesc scene = test::scene_from_json(json);
  const State s = test::simulate(scene);
  const Real expected = v * T - v * v / (2 * mu * g);
  Vec3 c = Vec3::Zero();
  for (const Vec3& x : s.position) c += x / Real(s.position.size());
  EXPECT_NEAR(c.x(), expected, v * h);
  EXPECT_NEAR(c.y(), 0, 1e-9);
  // It moves with the floor at the end: velocity v.
  for (const Vec3& u : s.velocity) EXPECT_NEAR(u.x(), v, 1e-9);
}

// A sphere on keyframes sweeps through a hanging curtain: the curtain is pushed aside and, at
// the end of every frame, no particle is inside the sphere (contacts are projected last in
// each iteration, hard).
TEST(MovingColliders, AKeyframedSphereSweepsClothAndNoParticleEndsInsideIt) {
  const std::string json = R"({"name": "sweep", "dt": 0.01, "frames": 100, "gravity": [0, -9.81, 0],
    "solver": {"name": "xpbd", "iterations": 10, "substeps": 4},
    "objects": [{"type": "cloth", "size": [1, 1], "resolution": [16, 16], "center": [0, 1, 0], "normal": [0, 0, 1],
                 "material": {"density": 0.2, "stretch_compliance": 1e-7, "bend_compliance": 1e-2},
                 "pin": {"box_min": [-1, 1.49, -1], "box_max": [1, 1.51, 1]}}],
    "colliders": [{"type": "sphere", "center": [0, 0.9, -0.6], "radius": 0.25, "friction": 0.2,
                   "motion": [{"time": 0}, {"time": 1, "translate": [0, 0, 1.2]}]}]})";
  const SceneDesc scene = test::scene_from_json(json);
  Real worst = 0, pushed = 0;
  test::simulate(scene, [&](const Model& model, const State& state) {
    Mat3 R;
    Vec3 T;
    collision::pose_at(model, model.colliders[0], state.time, R, T);
    const Vec3 center = model.colliders[0].center + T;
    for (std::size_t i = 0; i < state.position.size(); ++i) {
      worst = std::max(worst, 0.25 - (state.position[i] - center).norm());
      pushed = std::max(pushed, state.position[i].z());
    }
  });
  EXPECT_LE(worst, 1e-9);
  EXPECT_GT(pushed, 0.3);  // the sphere (ending at z = 0.6) carried the cloth forward
}

// A cloth falls on the shipped torus as a solid mesh collider: at the end of every frame no
// particle is inside it, and the torus holds the cloth up (its centre rests on the ring's top).
TEST(MeshCollider, NoParticleInsideTheTorusAfterACloth) {
  const SceneDesc scene = parse_scene(R"({"name": "t", "dt": 0.01, "frames": 80,
    "solver": {"name": "xpbd", "iterations": 10, "substeps": 4},
    "objects": [{"type": "cloth", "size": [1, 1], "resolution": [20, 20], "center": [0, 0.4, 0], "normal": [0, 1, 0],
                 "material": {"density": 0.2, "stretch_compliance": 1e-7, "bend_compliance": 1e-3}}],
    "colliders": [{"type": "mesh", "file": "torus.obj", "friction": 0.3}]})", "t.json", TAUT_SOURCE_DIR "/scenes");
  Real worst = 0;
  std::size_t contacts = 0;
  const Model model = build_model(scene);
  auto solver = make_solver(scene.solver, model);
  State state = initial_state(model);
  for (int f = 0; f < scene.frames; ++f) {
    contacts = solver->step(model, state, step_options(scene)).contacts;
    Vec3 n;
    for (const Vec3& x : state.position) worst = std::max(worst, -signed_distance(model.colliders[0], x, n));
  }
  EXPECT_LE(worst, 1e-9);
  EXPECT_GT(contacts, 10u);
  // The particles over the ring's top (x = 0.3, z = 0) rest on it, at y = r = 0.12 (the mesh
  // within its sagitta bound of 5e-3 m, the particles up to 0.04 m off the top).
  Real rest = 1e9;
  for (const Vec3& x : state.position)
    if (std::hypot(x.x() - 0.3, x.z()) < 0.04) rest = std::min(rest, x.y());
  EXPECT_NEAR(rest, 0.12, 0.012);
}

// A deforming mesh collider: a cube (half size 0.5 at frame 0, 0.7 at frame 1, 0.9 at frame 2,
// 2 frames per second) grows under a small cloth resting on its top. The surface between files
// is the linear blend of the vertices: at frame 0.5 the top is at 0.6. The cloth is carried up
// with the top (0.4 m/s, so it leaves the top by only v^2 / 2g = 8 mm when the growth stops at
// t = 1 s, the last file held), never inside, and rests on the final top.
void write_cube(const std::string& path, Real h, int faces = 6) {
  std::ofstream f(path);
  for (int k = 0; k < 8; ++k) f << "v " << ((k & 1) ? h : -h) << " " << ((k & 2) ? h : -h) << " " << ((k & 4) ? h : -h) << "\n";
  // Outward quads of the vertex numbering above (x: bit 0, y: bit 1, z: bit 2), 1-based.
  const char* quads[6] = {"1 3 4 2", "5 6 8 7", "1 2 6 5", "3 7 8 4", "2 4 8 6", "1 5 7 3"};
  for (int q = 0; q < faces; ++q) f << "f " << quads[q] << "\n";
}

// A deforming shell whose centre vertex slides onto an edge neighbour (files 1 and 2: two faces
// with no area, for a tenth of a second), as a skinned export's pinched faces do: the searches
// near those faces stay finite (the tests trap invalid operations) and the cloth lies on the
// flat shell throughout.
TEST(DeformingMesh, FacesThatCollapseLeaveTheRunFinite) {
  const std::string dir = ::testing::TempDir() + "/taut_collapse";
  std::filesystem::create_directories(dir);
  for (int k = 0; k < 4; ++k) {
    std::ofstream f(dir + "/sheet_" + std::to_string(k) + ".obj");
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 3; ++i) {
        const bool centre = i == 1 && j == 1, collapsed = k == 1 || k == 2;
        f << "v " << (centre ? 0.0 : 0.3 * (i - 1)) << " 0 " << (centre ? (collapsed ? -0.3 : 0.0) : 0.3 * (j - 1)) << "\n";
      }
    // 3 x 3 vertices (x fastest), two triangles a quad; the centre is vertex 5 (1-based).
    f << "f 1 4 5\nf 1 5 2\nf 2 5 6\nf 2 6 3\nf 4 7 8\nf 4 8 5\nf 5 8 9\nf 5 9 6\n";
  }
  const SceneDesc scene = parse_scene(R"({"name": "t", "dt": 0.01, "frames": 30,
    "solver": {"name": "xpbd", "iterations": 4, "substeps": 4},
    "objects": [{"type": "cloth", "size": [0.3, 0.3], "resolution": [8, 8], "center": [0, 0.02, -0.1], "normal": [0, 1, 0],
                 "material": {"density": 0.1}}],
    "colliders": [{"type": "mesh", "sequence": "sheet_%d.obj", "fps": 10, "margin": 0.005}]})",
                                      "t.json", dir);
  ASSERT_EQ(scene.colliders[0].sequence.size(), 4u);
  const State s = test::simulate(scene, [&](const Model&, const State& state) {
    for (const Vec3& x : state.position) {
      ASSERT_TRUE(x.allFinite()) << "t = " << state.time;
      ASSERT_GT(x.y(), 0.005 - 1e-3) << "t = " << state.time;  // on the shell, its margin kept
    }
  });
  for (const Vec3& x : s.position) EXPECT_NEAR(x.y(), 0.005, 2e-3);
}

TEST(DeformingMesh, AGrowingCubeCarriesTheClothOnItsTop) {
  const std::string dir = ::testing::TempDir() + "/taut_grow";
  std::filesystem::create_directories(dir + "/anim");
  for (int k = 0; k < 3; ++k) {
    char name[64];
    std::snprintf(name, sizeof name, "/anim/cube_%03d.obj", k + 5);
    write_cube(dir + name, 0.5 + 0.2 * k);
  }
  const SceneDesc scene = parse_scene(R"({"name": "t", "dt": 0.01, "frames": 150,
    "solver": {"name": "xpbd", "iterations": 4, "substeps": 4},
    "objects": [{"type": "cloth", "size": [0.1, 0.1], "resolution": [3, 3], "center": [0, 0.5, 0], "normal": [0, 1, 0],
                 "material": {"density": 0.1, "stretch_compliance": 0}, "bending": "none"}],
    "colliders": [{"type": "mesh", "sequence": "anim/cube_%03d.obj", "start": 5, "fps": 2, "friction": 0.5}]})",
                                      "t.json", dir);
  ASSERT_EQ(scene.colliders[0].sequence.size(), 3u);
  const Model model = build_model(scene);
  const Collider& c = model.colliders[0];
  ASSERT_TRUE(c.mesh_frames);
  ColliderMesh at = *c.mesh;
  collision::mesh_vertices_at(c, 0.25, at.vertices);  // frame 0.5
  collision::refit(at);
  Vec3 n;
  EXPECT_NEAR(collision::mesh_signed_distance(at, Vec3(0.1, 2, -0.2), nullptr, 1e9, n), 2 - 0.6, 1e-12);
  EXPECT_NEAR(collision::mesh_signed_distance(at, Vec3(0.1, 0.2, -0.2), nullptr, 1e9, n), 0.2 - 0.6, 1e-12);
  collision::mesh_vertices_at(c, 5.0, at.vertices);  // held after the last
  collision::refit(at);
  EXPECT_NEAR(collision::mesh_signed_distance(at, Vec3(0, 0, 0), nullptr, 1e9, n), -0.9, 1e-12);
  // The run: no particle inside the surface at its pose of the frame's time, on top at the end.
  Real worst = 0;
  const State s = test::simulate(scene, [&](const Model& m, const State& state) {
    ColliderMesh now = *m.colliders[0].mesh;
    collision::mesh_vertices_at(m.colliders[0], state.time, now.vertices);
    collision::refit(now);
    Vec3 nn;
    for (const Vec3& x : state.position) worst = std::max(worst, -collision::mesh_signed_distance(now, x, nullptr, 1e9, nn));
  });
  EXPECT_LE(worst, 1e-9);
  for (const Vec3& x : s.position) EXPECT_NEAR(x.y(), 0.9, 1e-3);  // resting on the final top (gravity's sag: h^2 g)
  // A topology change is an error naming the first file that differs.
  write_cube(dir + "/anim/cube_006.obj", 0.7, 5);
  try {
    build_model(scene);
    ADD_FAILURE() << "no error for a changed topology";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cube_006.obj"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace taut
