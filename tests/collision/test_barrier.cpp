// The IPC contact barrier and lagged friction of the energy-based solvers
// (src/collision/barrier.hpp): finite-difference checks of every collider shape's pair terms,
// static, moving and deforming; the potential's assembly; the step bound; the rest state.
#include <gtest/gtest.h>

#include <taut/taut.hpp>

#include "collision/barrier.hpp"
#include "fd_check.hpp"
#include "test_util.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>

#include <unistd.h>

namespace taut {
namespace {

// In a directory of this process's own: ctest runs the tests that share it in parallel, and a
// file another process is rewriting reads as truncated ("the mesh has no faces").
std::string write_cube_obj() {
  const std::string dir = ::testing::TempDir() + "/taut_barrier_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  std::ofstream f(dir + "/cube.obj");
  f << "v -0.5 -0.5 -0.5\nv 0.5 -0.5 -0.5\nv 0.5 0.5 -0.5\nv -0.5 0.5 -0.5\n"
       "v -0.5 -0.5 0.5\nv 0.5 -0.5 0.5\nv 0.5 0.5 0.5\nv -0.5 0.5 0.5\n"
       "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 3 4 8 7\nf 2 3 7 6\nf 1 5 8 4\n";
  return dir;
}

// Every shape once, in a scene the barrier tests share (a tiny cloth far away: the model's
// colliders are what is used). The capsule's axis is x in [-0.5, 0.5]; the box and the mesh are
// the unit cube, rotated for the box.
Model shapes_model() {
  const std::string dir = write_cube_obj();
  const SceneDesc scene = parse_scene(R"({"name": "t", "dt": 0.01, "objects": [{"type": "cloth", "resolution": [2, 2], "center": [0, 50, 0]}],
    "colliders": [{"type": "plane", "point": [0, 0.1, 0], "normal": [0.3, 1, -0.2], "friction": 0.4, "margin": 0.01},
                  {"type": "sphere", "center": [0, 0, 0], "radius": 0.5, "friction": 0.3},
                  {"type": "capsule", "a": [-0.5, 0, 0], "b": [0.5, 0, 0], "radius": 0.25, "friction": 0.3, "margin": 0.005},
                  {"type": "box", "center": [0, 0, 0], "size": [1, 1, 1], "rotate": [20, -10, 35], "friction": 0.5},
                  {"type": "mesh", "file": "cube.obj", "friction": 0.5}]})",
                                      "t.json", dir);
  Model model = build_model(scene);
  std::filesystem::remove_all(dir);  // read: the model holds the mesh
  return model;
}

struct PairCase {
  std::uint32_t collider;
  Vec3 x, x_start;  // world: x where the terms are checked, x_start the lag point (x_n)
  const char* what;
};

// FD of the pair's energy against its gradient, and of its gradient against its exact
// (unprojected) Hessian. dhat = 0.1, points at d in (0.02, 0.08) so the log barrier's third
// derivative (~ kappa / d) keeps central differences of step 1e-6 at ~1e-8 relative.
void check_pair(const Model& model, const ColliderPose& pose, const PairCase& k, Real slip) {
  const Collider& c = model.colliders[k.collider];
  const Real dhat = 0.1, kappa = 7.0;
  Real d0;
  const BarrierPair pair = collision::lag_pair(0, k.collider, c, pose, kappa, dhat, k.x_start, d0);
  ASSERT_GT(d0, 0) << k.what;
  ASSERT_LT(d0, dhat) << k.what;
  ASSERT_GT(pair.mu_lambda, 0) << k.what;  // friction is on: the check covers it
  Vec3 n;
  const Real d = collision::pair_distance(pair, c, pose, k.x, n);
  ASSERT_GT(d, 0.015) << k.what;
  ASSERT_LT(d, 0.085) << k.what;
  auto energy = [&](const Eigen::VectorXd& v) {
    return collision::pair_terms(pair, c, pose, dhat, slip, Vec3(v), nullptr, nullptr, false);
  };
  auto gradient = [&](const Eigen::VectorXd& v) {
    Vec3 g;
    collision::pair_terms(pair, c, pose, dhat, slip, Vec3(v), &g, nullptr, false);
    return Eigen::VectorXd(g);
  };
  Vec3 g;
  Mat3 H;
  collision::pair_terms(pair, c, pose, dhat, slip, k.x, &g, &H, false);
  SCOPED_TRACE(k.what);
  test::expect_gradient_matches(energy, Eigen::VectorXd(g), Eigen::VectorXd(k.x));
  test::expect_jacobian_matches(gradient, Eigen::MatrixXd(H), Eigen::VectorXd(k.x));
  // The PSD form Newton assembles: the exact block with its negative eigenvalues clamped.
  Mat3 Hp;
  collision::pair_terms(pair, c, pose, dhat, slip, k.x, nullptr, &Hp, true);
  EXPECT_GE(Eigen::SelfAdjointEigenSolver<Mat3>(Hp).eigenvalues().minCoeff(), -1e-12 * Hp.norm());
}

std::vector<PairCase> cases(const Model& m) {
  const Vec3 pn = m.colliders[0].normal;
  const Mat3 R = m.colliders[3].rotation;
  const Vec3 slide(0.004, 0.001, -0.003);  // x - x_start: a slip of ~5 mm
  auto pc = [&](std::uint32_t c, const Vec3& x, const char* what) { return PairCase{c, x, x - slide, what}; };
  return {
      // On the plane (through (0, 0.1, 0)), then 0.05 beyond its margin.
      pc(0, Vec3(0.2, 0.1, 0.3) - (Vec3(0.2, 0.1, 0.3) - m.colliders[0].point).dot(pn) * pn + (0.01 + 0.05) * pn, "plane"),
      pc(1, Vec3(0.2, 0.3, -0.4).normalized() * 0.55, "sphere"),
      pc(2, Vec3(0.05, 0, 0) + 0.295 * Vec3(0, 0.6, 0.8), "capsule side"),
      pc(2, Vec3(0.5, 0, 0) + Vec3(1, 0.4, -0.3).normalized() * 0.3, "capsule cap"),
      pc(3, R * Vec3(0.1, 0.55, -0.2), "box face"),
      pc(3, R * Vec3(0.1, 0.53, 0.53), "box edge"),
      pc(3, R * Vec3(0.53, 0.53, -0.53), "box corner"),
      pc(4, Vec3(0.1, 0.55, -0.2), "mesh face"),
      pc(4, Vec3(0.1, 0.53, 0.53), "mesh edge"),
      pc(4, Vec3(-0.53, 0.53, -0.53), "mesh vertex"),
  };
}

// Slips on both sides of the static-to-kinetic transition: slip = eps_v h of 1 m (every slip
// here is below it: the static branch) and of 1e-4 m (the kinetic branch).
TEST(Barrier, PairTermsMatchFiniteDifferencesForEveryShape) {
  const Model m = shapes_model();
  const ColliderPose still;
  for (const PairCase& k : cases(m))
    for (const Real slip : {1.0, 1e-4}) check_pair(m, still, k, slip);
}

// A collider on a rigid motion: the pair works in its defined pose through the end pose (x) and
// the start pose (x_n), so the chain rule brings R in; the same FD checks hold.
TEST(Barrier, PairTermsMatchFiniteDifferencesOnMovingColliders) {
  const Model m = shapes_model();
  ColliderPose pose;
  pose.moving = true;
  pose.rotation = Eigen::AngleAxis<Real>(0.4, Vec3(0.2, 1, 0.3).normalized()).toRotationMatrix();
  pose.translation = Vec3(0.3, -0.2, 0.1);
  pose.start_rotation = Eigen::AngleAxis<Real>(0.38, Vec3(0.2, 1, 0.3).normalized()).toRotationMatrix();
  pose.start_translation = Vec3(0.29, -0.2, 0.1);
  for (PairCase k : cases(m)) {
    // The same points relative to the moved collider: world = c + T + R (p - c).
    const Collider& c = m.colliders[k.collider];
    auto world = [&](const Vec3& p) { return Vec3(c.reference + pose.translation + pose.rotation * (p - c.reference)); };
    k.x = world(k.x);
    k.x_start = world(k.x_start);
    for (const Real slip : {1.0, 1e-4}) check_pair(m, pose, k, slip);
  }
}

// A deforming mesh: the surface at the substep's end (here the cube scaled by 1.1) and its
// start; the friction anchor moves with the surface.
TEST(Barrier, PairTermsMatchFiniteDifferencesOnADeformingMesh) {
  const Model m = shapes_model();
  ColliderPose pose;
  const ColliderMesh& base = *m.colliders[4].mesh;
  pose.deformed = std::make_shared<DeformedMesh>(DeformedMesh{&base, base, base.vertices});
  for (Vec3& v : pose.deformed->mesh.vertices) v *= 1.1;
  collision::refit(pose.deformed->mesh);
  for (const Vec3& x : {Vec3(0.1, 0.6, -0.2), Vec3(0.1, 0.58, 0.58), Vec3(-0.58, 0.58, -0.58)})
    for (const Real slip : {1.0, 1e-4}) check_pair(m, pose, PairCase{4, x, x - Vec3(0.004, 0.001, -0.003), "deforming mesh"}, slip);
}

// A small cloth drifting onto a sphere: the assembled G (inertia, springs, bending, barrier and
// friction) against finite differences of its value, through the set_step(State) path that
// runs the collide stage itself.
TEST(Barrier, PotentialGradientIncludesTheContacts) {
  const SceneDesc scene = test::scene_from_json(R"({"name": "t", "dt": 0.01, "frames": 1,
    "solver": {"name": "newton", "barrier_distance": 0.05},
    "objects": [{"type": "cloth", "size": [0.2, 0.2], "resolution": [4, 4], "center": [0, 0.52, 0], "normal": [0, 1, 0],
                 "velocity": [0.3, -0.5, 0.1]}],
    "colliders": [{"type": "sphere", "center": [0, 0, 0], "radius": 0.5, "friction": 0.4}]})");
  const Model model = build_model(scene);
  State state = initial_state(model);
  IncrementalPotential G(model);
  G.set_step(state, scene.dt);
  ASSERT_GT(G.contacts().size(), 10u);
  std::vector<Vec3> x = state.position;
  for (std::size_t i = 0; i < x.size(); ++i) x[i] += Vec3(0.002, -0.003, 0.001) * Real(i % 3);
  ASSERT_TRUE(G.feasible(x));
  Eigen::VectorXd g;
  G.gradient(x, g);
  auto value = [&](const Eigen::VectorXd& v) {
    std::vector<Vec3> p = x;
    for (std::size_t i = 0; i < p.size(); ++i) p[i] = v.segment<3>(3 * Eigen::Index(i));
    return G.value(p);
  };
  Eigen::VectorXd x0(3 * x.size());
  for (std::size_t i = 0; i < x.size(); ++i) x0.segment<3>(3 * Eigen::Index(i)) = x[i];
  test::expect_gradient_matches(value, g, x0, 1e-5);
}

// The step bound stops a particle moving straight into each shape before it reaches it: the
// bounded point keeps d >= d0 / 10 (the target) and, for the closed forms, lands on it.
TEST(Barrier, StepBoundNeverCrossesAndIsExactForPlanesAndSpheres) {
  const Model m = shapes_model();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<Real> u(-1, 1);
  for (std::uint32_t k = 0; k < m.colliders.size(); ++k) {
    const Collider& c = m.colliders[k];
    int bounded = 0;
    for (int trial = 0; trial < 300; ++trial) {
      const Vec3 x = Vec3(u(rng), u(rng), u(rng)).normalized() * 1.2;
      const Vec3 p = -2 * x + 0.5 * Vec3(u(rng), u(rng), u(rng));  // through the shape
      Vec3 n;
      const Real sd0 = collision::signed_distance(c, x, n);
      if (sd0 - c.margin <= 0) continue;
      const Real level = c.margin + 0.1 * (sd0 - c.margin);
      const Real t = collision::time_of_impact(c, x, p, level, &x, nullptr);
      // Dense sampling of [0, t]: never below the level.
      for (int s = 0; s <= 200; ++s)
        EXPECT_GE(collision::signed_distance(c, x + (t * s / 200) * p, n), level - 1e-12) << k;
      if (t < 1) {
        ++bounded;
        const Real at = collision::signed_distance(c, x + t * p, n);
        if (c.type == ColliderType::plane || c.type == ColliderType::sphere) EXPECT_NEAR(at, level, 1e-12);
        else EXPECT_LE(at - level, 0.011 * (sd0 - level));  // conservative advancement: within 1% of the gap
      }
    }
    EXPECT_GT(bounded, 100) << k;
  }
}

// A cloth lying flat just above dhat on a plane, without gravity: the barrier and the friction
// are zero there (d >= dhat, no lagged normal force), so every energy-based solver leaves it
// where it is (to round-off: projective's global step is a solve of S x = S x_n).
TEST(Barrier, ClothRestingJustAboveTheBarrierDoesNotMove) {
  for (const char* solver : {"newton", "quasi-newton", "vbd", "projective"}) {
    const std::string json = std::string(R"({"name": "rest", "dt": 0.01, "frames": 20, "gravity": [0, 0, 0],
      "solver": {"name": ")") + solver + R"(", "iterations": 20, "barrier_distance": 0.01},
      "objects": [{"type": "cloth", "size": [0.5, 0.5], "resolution": [6, 6], "center": [0, 0.0101, 0], "normal": [0, 1, 0],
                   "material": {"stretch_compliance": 1e-6}, "bending": "none"}],
      "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "friction": 0.5}]})";
    const SceneDesc scene = test::scene_from_json(json);
    const Model model = build_model(scene);
    const State s = test::simulate(scene);
    for (std::size_t i = 0; i < s.position.size(); ++i)
      EXPECT_LE((s.position[i] - model.rest_position[i]).norm(), 1e-12) << solver << " particle " << i;
  }
}

TEST(Barrier, BadBarrierKeysAreInputErrors) {
  for (const char* bad : {R"("barrier_distance": 0)", R"("barrier_distance": -1)", R"("barrier_stiffness": 0)",
                          R"("friction_velocity": -0.1)"}) {
    const std::string json = std::string(R"({"name": "t", "solver": {"name": "newton", )") + bad +
                             R"(}, "objects": [{"type": "cloth"}]})";
    try {
      test::scene_from_json(json);
      ADD_FAILURE() << bad;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("solver."), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace taut
