// The step pipeline (include/taut/solver.hpp) and the State it advances: restarts from a copied
// State are exact for every solver, controls (kinematic and pin targets, external forces) and
// scene motions are followed, the step reports non-finite states, and a solver re-prepares
// for another model.
#include "fp_traps.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace taut {
namespace {

// A pinned cloth with gravity: every element kind a solver might take, chosen per solver.
std::string cloth(const std::string& solver, const std::string& extra_material = "", const std::string& bending = "dihedral",
                  int resolution = 6) {
  const std::string r = std::to_string(resolution);
  return R"({"name": "c", "dt": 0.02, "frames": 6,
    "solver": )" + solver + R"(,
    "objects": [{"name": "cloth", "type": "cloth", "size": [0.4, 0.4], "resolution": [)" + r + ", " + r + R"(],
      "center": [0, 1, 0], "normal": [0, 0, 1], "bending": ")" + bending + R"(",
      "material": {"density": 0.2, )" + extra_material + R"("young": 1e5, "thickness": 0.001},
      "pin": [{"box_min": [-1, 1.19, -1], "box_max": [1, 1.21, 1]},
              {"indices": [0], "compliance": 1e-4, "offset": [0, 0.01, 0]}]}]})";
}

std::string solid(const std::string& solver, const std::string& material, const std::string& cells = "[1, 3, 1]") {
  return R"({"name": "s", "dt": 0.02, "frames": 6, "solver": )" + solver + R"(,
    "objects": [{"name": "box", "type": "box", "size": [0.1, 0.3, 0.1], "cells": )" + cells + R"(, "center": [0, 1, 0],
      "material": {"model": ")" + material + R"(", "density": 1000, "young": 1e5, "poisson": 0.3},
      "pin": {"box_min": [-1, 1.14, -1], "box_max": [1, 1.16, 1]}}]})";
}

// A 24 x 24 cloth (or n x n) dropped 5 mm above a sphere: contacts from the first frames on.
std::string on_sphere(const std::string& solver, const std::string& bending = "dihedral", int n = 24) {
  const std::string res = std::to_string(n);
  return R"({"name": "d", "dt": 0.02, "frames": 6, "solver": )" + solver + R"(,
    "objects": [{"name": "cloth", "type": "cloth", "size": [0.4, 0.4], "resolution": [)" + res + ", " + res +
         R"(], "center": [0, 0.205, 0],
      "normal": [0, 1, 0], "bending": ")" + bending + R"(", "material": {"density": 0.2, "young": 1e5, "thickness": 0.001}}],
    "colliders": [{"type": "sphere", "center": [0, 0, 0], "radius": 0.2, "friction": 0.3}]})";
}

struct RestartCase {
  std::string name, scene;
};

// Six frames in one go against three, a copy of the State into a fresh solver, three more:
// the same bits (everything a solver carries lives in State). The copy goes through a
// checkpoint's bytes (include/taut/checkpoint.hpp), as `taut run --resume` reads it.
class Restart : public ::testing::TestWithParam<RestartCase> {};

TEST_P(Restart, FromACopiedStateIsBitIdentical) {
  const SceneDesc scene = test::scene_from_json(GetParam().scene);
  const Model model = build_model(scene);
  const StepOptions options = step_options(scene, 1);
  auto straight = make_solver(scene.solver, model);
  State a = initial_state(model);
  for (int f = 0; f < 6; ++f) ASSERT_EQ(straight->step(model, a, options).status, StepStatus::ok);

  auto first = make_solver(scene.solver, model);
  State b = initial_state(model);
  for (int f = 0; f < 3; ++f) first->step(model, b, options);
  Checkpoint saved;
  saved.state = b;
  const State copy = decode_checkpoint(encode_checkpoint(saved), "checkpoint").state;
  first.reset();
  auto second = make_solver(scene.solver, model);
  State c = copy;
  for (int f = 0; f < 3; ++f) second->step(model, c, options);
  for (std::size_t i = 0; i < a.position.size(); ++i) {
    ASSERT_EQ(a.position[i], c.position[i]) << "particle " << i;
    ASSERT_EQ(a.velocity[i], c.velocity[i]) << "particle " << i;
  }
  // And the run moved: a test of nothing would pass the equalities above.
  Real moved = 0;
  for (std::size_t i = 0; i < a.position.size(); ++i) moved = std::max(moved, (a.position[i] - model.rest_position[i]).norm());
  EXPECT_GT(moved, 1e-4);
}

INSTANTIATE_TEST_SUITE_P(
    EverySolver, Restart,
    ::testing::Values(
        RestartCase{"pbd", cloth(R"({"name": "pbd", "iterations": 8, "substeps": 2})")},
        RestartCase{"xpbd_tethers", R"({"name": "t", "dt": 0.02, "frames": 6,
          "solver": {"name": "xpbd", "iterations": 5},
          "objects": [{"name": "rope", "type": "rope", "start": [0, 1, 0], "end": [1, 1, 0], "segments": 8,
            "tethers": true, "material": {"density": 0.1, "young": 1e3, "radius": 0.005}, "pin": {"indices": [0]}}]})"},
        RestartCase{"xpbd_adaptive_substeps",
                    on_sphere(R"({"name": "xpbd", "iterations": 8, "max_substeps": 8, "substep_motion": 0.002})")},
        RestartCase{"xpbd_chebyshev_auto", cloth(R"({"name": "xpbd", "iterations": 30, "chebyshev": "auto"})")},
        RestartCase{"xpbd_primal_jacobi",
                    cloth(R"({"name": "xpbd", "scheme": "jacobi", "iterations": 8, "primal_correction": true})")},
        RestartCase{"xpbd_tets", solid(R"({"name": "xpbd", "iterations": 10, "substeps": 2})", "neo-hookean")},
        RestartCase{"newton", cloth(R"({"name": "newton", "iterations": 30})")},
        RestartCase{"newton_tets", solid(R"({"name": "newton", "iterations": 30})", "stvk")},
        RestartCase{"vbd_adaptive", cloth(R"({"name": "vbd", "iterations": 10, "initial_guess": "adaptive"})")},
        RestartCase{"projective", solid(R"({"name": "projective", "iterations": 10})", "corotated")},
        RestartCase{"quasi_newton", solid(R"({"name": "quasi-newton", "iterations": 10})", "corotated")},
        RestartCase{"xpbd_isometric", cloth(R"({"name": "xpbd", "iterations": 8})", "", "isometric")},
        RestartCase{"projective_isometric", cloth(R"({"name": "projective", "iterations": 10})", "", "isometric")},
        RestartCase{"stable_constrained", cloth(R"({"name": "stable-constrained", "iterations": 20})")},
        RestartCase{"stable_constrained_sphere",  // 10 x 10: its sparse LU is the sanitizer tier's slowest test at 24
                    on_sphere(R"({"name": "stable-constrained", "iterations": 10})", "dihedral", 10)},
        RestartCase{"fast_projection", R"({"name": "r", "dt": 0.02, "frames": 6,
          "solver": {"name": "fast-projection", "iterations": 20},
          "objects": [{"name": "rope", "type": "rope", "start": [0, 1, 0], "end": [0.5, 1, 0], "segments": 6,
            "material": {"density": 0.1}, "pin": {"indices": [0]}}]})"},
        RestartCase{"fast_projection_sphere", R"({"name": "r", "dt": 0.02, "frames": 6,
          "solver": {"name": "fast-projection", "iterations": 20},
          "objects": [{"name": "rope", "type": "rope", "start": [0, 1, 0], "end": [0.5, 1, 0], "segments": 6,
            "material": {"density": 0.1}, "pin": {"indices": [0]}}],
          "colliders": [{"type": "sphere", "center": [0.3, 0.85, 0], "radius": 0.14, "friction": 0.3}]})"}),
    [](const auto& info) { return info.param.name; });

// The thread count must not change a result (issue 14, TEST-AUDIT item 10): three frames on 1,
// 2 and 4 threads, the same bits, for every solver. The scenes are large enough that each
// parallel loop does split (more than 512 elements: 24 x 24 cloth has 1 728 springs, the
// 4 x 12 x 4 box 960 tetrahedra; stable-constrained, serial today, on a 16 x 16 cloth); four
// threads on two cores still split every loop four ways.
class Threads : public ::testing::TestWithParam<RestartCase> {};

TEST_P(Threads, ResultDoesNotDependOnTheThreadCount) {
  const SceneDesc scene = test::scene_from_json(GetParam().scene);
  const Model model = build_model(scene);
  std::size_t contacts = 0;
  auto run = [&](int threads) {
    auto solver = make_solver(scene.solver, model);
    const StepOptions options = step_options(scene, threads);
    State s = initial_state(model);
    for (int f = 0; f < 3; ++f) {
      const StepReport report = solver->step(model, s, options);
      EXPECT_EQ(report.status, StepStatus::ok);
      contacts = std::max(contacts, report.contacts);
    }
    return s;
  };
  const State serial = run(1);
  if (!model.colliders.empty()) {
    EXPECT_GT(contacts, 0u) << "the cloth must reach the sphere";
  }
  Real moved = 0;
  for (std::size_t i = 0; i < serial.position.size(); ++i)
    moved = std::max(moved, (serial.position[i] - model.rest_position[i]).norm());
  EXPECT_GT(moved, 1e-4);
  for (int threads : {2, 4}) {
    const State parallel = run(threads);
    for (std::size_t i = 0; i < serial.position.size(); ++i) {
      ASSERT_EQ(serial.position[i], parallel.position[i]) << threads << " threads, particle " << i;
      ASSERT_EQ(serial.velocity[i], parallel.velocity[i]) << threads << " threads, particle " << i;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    EverySolver, Threads,
    ::testing::Values(
        RestartCase{"pbd_colored", cloth(R"({"name": "pbd", "scheme": "colored-gauss-seidel", "iterations": 8})", "", "dihedral", 24)},
        RestartCase{"xpbd_jacobi", cloth(R"({"name": "xpbd", "scheme": "jacobi", "iterations": 8})", "", "dihedral", 24)},
        RestartCase{"xpbd_tets", solid(R"({"name": "xpbd", "scheme": "colored-gauss-seidel", "iterations": 5})", "neo-hookean", "[4, 12, 4]")},
        RestartCase{"newton", cloth(R"({"name": "newton", "iterations": 5})", "", "dihedral", 24)},
        RestartCase{"vbd", cloth(R"({"name": "vbd", "iterations": 10})", "", "dihedral", 24)},
        RestartCase{"vbd_tets", solid(R"({"name": "vbd", "iterations": 5})", "stvk", "[4, 12, 4]")},
        RestartCase{"projective_tets", solid(R"({"name": "projective", "iterations": 10})", "corotated", "[4, 12, 4]")},
        RestartCase{"projective_isometric", cloth(R"({"name": "projective", "iterations": 10})", "", "isometric", 24)},
        RestartCase{"quasi_newton_tets", solid(R"({"name": "quasi-newton", "iterations": 10})", "corotated", "[4, 12, 4]")},
        RestartCase{"stable_constrained", cloth(R"({"name": "stable-constrained", "iterations": 5})", "", "dihedral", 16)},
        // With colliders (the contact barrier of the energy solvers, the contact list of xpbd).
        RestartCase{"xpbd_colored_sphere", on_sphere(R"({"name": "xpbd", "scheme": "colored-gauss-seidel", "iterations": 8})")},
        RestartCase{"newton_sphere", on_sphere(R"({"name": "newton", "iterations": 10})")},
        RestartCase{"vbd_sphere", on_sphere(R"({"name": "vbd", "iterations": 10})")},
        RestartCase{"projective_sphere", on_sphere(R"({"name": "projective", "iterations": 10})", "isometric")},
        RestartCase{"quasi_newton_sphere", on_sphere(R"({"name": "quasi-newton", "iterations": 10})")}),
    [](const auto& info) { return info.param.name; });

// A hard pin with a motion sits exactly on its path at the end of every substep, and its
// velocity is the path's secant velocity.
TEST(Pipeline, MovingPinSitsOnItsPath) {
  const SceneDesc scene = test::scene_from_json(R"({"name": "m", "dt": 0.05, "frames": 30, "gravity": [0, -9.81, 0],
    "solver": {"name": "xpbd", "iterations": 10, "substeps": 3},
    "objects": [{"name": "rope", "type": "rope", "start": [0, 1, 0], "end": [1, 1, 0], "segments": 10,
      "material": {"density": 0.1, "young": 1e6, "radius": 0.005},
      "pin": {"indices": [0, 1], "motion": [{"time": 0.2, "translate": [0, 0, 0]},
                                           {"time": 1.0, "translate": [0.5, 0, 0], "rotate": [0, 90, 0]}]}}]})");
  const Model model = build_model(scene);
  ASSERT_EQ(model.kinematic.size(), 2u);
  ASSERT_EQ(model.motions.size(), 1u);
  const PinMotion& motion = model.motions[0];
  const Vec3 c = motion.centroid;  // (0.05, 1, 0)
  EXPECT_NEAR(c.x(), 0.05, 1e-15);
  auto solver = make_solver(scene.solver, model);
  State state = initial_state(model);
  StepOptions one = step_options(scene, 1);
  one.dt = scene.dt / 3;  // one substep per step: check every substep
  one.substeps = 1;
  for (int s = 1; s <= 90; ++s) {
    const std::vector<Vec3> before = state.position;
    solver->step(model, state, one);
    const Real t = state.time;  // the pipeline's clock: t0 + h
    ASSERT_NEAR(t, s * one.dt, 1e-12);
    for (std::size_t k = 0; k < 2; ++k) {
      const Index i = model.kinematic[k];
      const Vec3 p = motion.apply(t, model.rest_position[std::size_t(i)]);
      ASSERT_EQ(state.position[std::size_t(i)], p) << "t = " << t;
      ASSERT_LT((state.velocity[std::size_t(i)] - (p - before[std::size_t(i)]) / one.dt).norm(), 1e-12);
    }
  }
  // Held after the last key: translated by 0.5 in x and rotated 90 degrees about y about the
  // centroid, so particle 0 (0.05 left of it) ends 0.05 along +z of it: Ry(90) x = -z, -x -> +z.
  const Vec3 end = motion.apply(1.5, model.rest_position[0]);
  EXPECT_LT((end - (c + Vec3(0.5, 0, 0.05))).norm(), 1e-15);
  // Before the first key the pose is the first key's (held).
  EXPECT_EQ(motion.apply(0.1, model.rest_position[1]), model.rest_position[1]);
  // A compliant pin with a motion: its target in the controls follows the path.
  const SceneDesc soft = test::scene_from_json(R"({"name": "m", "dt": 0.05, "frames": 4,
    "solver": {"name": "xpbd", "iterations": 5},
    "objects": [{"name": "rope", "type": "rope", "start": [0, 1, 0], "end": [1, 1, 0], "segments": 4,
      "material": {"density": 0.1, "young": 1e6, "radius": 0.005},
      "pin": {"indices": [0], "compliance": 1e-6, "motion": [{"time": 0}, {"time": 1, "translate": [0, 0.5, 0]}]}}]})");
  const Model sm = build_model(soft);
  ASSERT_EQ(sm.pins.size(), 1u);
  State ss = initial_state(sm);
  auto ssolver = make_solver(soft.solver, sm);
  for (int f = 1; f <= 4; ++f) ssolver->step(sm, ss, step_options(soft, 1));
  EXPECT_LT((ss.controls.pin_target[0] - (sm.pins.target[0] + Vec3(0, 0.1, 0))).norm(), 1e-12);
  EXPECT_GT(ss.position[0].y(), 1.05);  // pulled up along
  // Halfway between keys: half the translation and 45 degrees (slerp).
  const Vec3 mid = motion.apply(0.6, model.rest_position[0]);
  const Real r = 0.05 / std::sqrt(2.0);
  EXPECT_LT((mid - (c + Vec3(0.25, 0, 0) + Vec3(-r, 0, r))).norm(), 1e-14);
}

// step_frame, the run loop's frame (and the Python module's step): frame + 1 and the exact frame
// time f * dt while the state is on the grid of its dt, which is what a pin's motion reads; off
// that grid (another dt) the pipeline's own clock t0 + substeps * h.
TEST(Pipeline, StepFrameKeepsExactFrameTimes) {
  const SceneDesc scene = load_scene("rope", {"dt=0.1", "solver.substeps=3"});
  const Model model = build_model(scene);
  auto solver = make_solver(scene.solver, model);
  State state = initial_state(model);
  const StepOptions step = step_options(scene, 1);
  for (int f = 1; f <= 10; ++f) {
    step_frame(*solver, model, state, step);
    ASSERT_EQ(state.frame, f);
    ASSERT_EQ(state.time, f * 0.1);
  }
  StepOptions other = step;
  other.dt = 0.05;  // 1.0 is not 10 * 0.05: off this dt's grid
  step_frame(*solver, model, state, other);
  EXPECT_EQ(state.frame, 11);
  EXPECT_EQ(state.time, 1.0 + 3 * (0.05 / 3));
}

// Controls set through the API between steps: a kinematic particle follows its target on a
// straight line over the substeps; a compliant pin target pulls; an external force enters
// the prediction y = x + h v + h^2 (g + f/m).
TEST(Pipeline, ControlsAreFollowed) {
  const SceneDesc scene = test::scene_from_json(R"({"name": "k", "dt": 0.01, "frames": 1, "gravity": [0, 0, 0],
    "solver": {"name": "xpbd", "iterations": 5, "substeps": 4},
    "objects": [{"name": "rope", "type": "rope", "start": [0, 1, 0], "end": [1, 1, 0], "segments": 4,
      "material": {"density": 0.1, "young": 1e6, "radius": 0.005},
      "pin": [{"indices": [0]}, {"indices": [4], "compliance": 1e-6}]}]})");
  const Model model = build_model(scene);
  auto solver = make_solver(scene.solver, model);
  State state = initial_state(model);
  ASSERT_EQ(state.controls.kinematic_target.size(), 1u);
  ASSERT_EQ(state.controls.pin_target.size(), 1u);
  const StepOptions options = step_options(scene, 1);
  // Kinematic: 4 cm up in one step, 1 cm per substep, velocity 1 cm / 2.5 ms at the end.
  state.controls.kinematic_target[0] = model.rest_position[0] + Vec3(0, 0.04, 0);
  solver->step(model, state, options);
  EXPECT_EQ(state.position[0], model.rest_position[0] + Vec3(0, 0.04, 0));
  EXPECT_NEAR(state.velocity[0].y(), 0.01 / 0.0025, 1e-9);
  // The rest of the rope was pulled along (not at rest any more).
  EXPECT_GT(state.position[1].y(), 1.0 + 1e-6);
  // The next step holds the target: velocity 0 at the kinematic particle.
  solver->step(model, state, options);
  EXPECT_EQ(state.velocity[0], Vec3::Zero());

  // External force on one free particle of an otherwise empty scene: one substep of XPBD with
  // nothing to project is the prediction itself, x = x0 + h^2 f / m.
  const SceneDesc single = test::scene_from_json(R"({"name": "f", "dt": 0.01, "frames": 1, "gravity": [0, 0, 0],
    "solver": {"name": "xpbd", "iterations": 1},
    "objects": [{"name": "rope", "type": "rope", "start": [0, 0, 0], "end": [1, 0, 0], "segments": 1,
      "material": {"density": 0.1, "young": 1e6, "radius": 0.005}, "pin": {"indices": [0]}}]})");
  const Model m1 = build_model(single);
  auto s1 = make_solver(single.solver, m1);
  State st = initial_state(m1);
  st.controls.external_force.assign(m1.particle_count(), Vec3::Zero());
  // A force along the rope stretches the spring: use one across it and the spring's first-order
  // response is zero; the closed form holds to the spring's second-order term.
  st.controls.external_force[1] = Vec3(0, 0, 2.0);
  s1->step(m1, st, step_options(single, 1));
  const Real expected = 0.01 * 0.01 * 2.0 / m1.mass[1];
  EXPECT_NEAR(st.position[1].z(), expected, 1e-3 * expected);

  // Compliant pin target moved 1 cm: the pinned end follows (compliance 1e-6 m/N is stiff).
  State pulled = initial_state(model);
  pulled.controls.pin_target[0] += Vec3(0, 0, 0.01);
  for (int f = 0; f < 50; ++f) solver->step(model, pulled, options);
  EXPECT_GT(pulled.position[4].z(), 0.005);
}

TEST(Pipeline, ReportsNonFiniteStatesAndBadSizes) {
  const SceneDesc scene = test::scene_from_json(cloth(R"({"name": "xpbd", "iterations": 4})"));
  const Model model = build_model(scene);
  auto solver = make_solver(scene.solver, model);
  State state = initial_state(model);
  const Index bad = 7;
  ASSERT_GT(model.inverse_mass[bad], 0);
  const taut_test::FpTrapsOff traps_off;  // the NaN below is the point of the test
  state.velocity[bad] = Vec3(std::numeric_limits<Real>::quiet_NaN(), 0, 0);
  const StepReport report = solver->step(model, state, step_options(scene, 1));
  EXPECT_EQ(report.status, StepStatus::non_finite);
  EXPECT_LE(report.bad_particle, bad);  // the first non-finite particle: NaN spreads through neighbours
  EXPECT_GE(report.bad_particle, 0);
  State wrong = initial_state(model);
  wrong.controls.pin_target.clear();
  EXPECT_THROW(solver->step(model, wrong, step_options(scene, 1)), InputError);
}

// One solver object stepped on two models in turn: it re-prepares (another model, or the same
// one after mark_changed) and gives what a fresh solver gives.
TEST(Pipeline, SolverRepreparesForAnotherModel) {
  const SceneDesc small = test::scene_from_json(cloth(R"({"name": "newton", "iterations": 20})"));
  const SceneDesc large = test::scene_from_json(cloth(R"({"name": "newton", "iterations": 20})"), {"objects.0.resolution=[9,9]"});
  const Model a = build_model(small), b = build_model(large);
  ASSERT_NE(a.particle_count(), b.particle_count());
  auto solver = make_solver(small.solver, a);
  State sa = initial_state(a), sb = initial_state(b), fresh = initial_state(b);
  const StepOptions options = step_options(small, 1);
  solver->step(a, sa, options);
  solver->step(b, sb, options);
  make_solver(large.solver, b)->step(b, fresh, options);
  for (std::size_t i = 0; i < sb.position.size(); ++i) ASSERT_EQ(sb.position[i], fresh.position[i]);
  Model edited = a;
  const std::uint64_t before = edited.revision;
  mark_changed(edited);
  EXPECT_NE(edited.revision, before);
  EXPECT_FALSE(solver->is_prepared_for(edited));
  State se = initial_state(edited);
  solver->step(edited, se, options);
  EXPECT_TRUE(solver->is_prepared_for(edited));
}

// The collide stage lists the pairs near the prediction, sorted by particle, and PBD projects
// them: a cloth dropped on a plane rests on it.
TEST(Pipeline, CollideStageListsContactsThatXpbdProjects) {
  const SceneDesc scene = test::scene_from_json(R"({"name": "p", "dt": 0.01, "frames": 60, "gravity": [0, -9.81, 0],
    "solver": {"name": "xpbd", "iterations": 10, "substeps": 2},
    "objects": [{"name": "cloth", "type": "cloth", "size": [0.4, 0.4], "resolution": [5, 5],
      "center": [0, 0.05, 0], "normal": [0, 1, 0],
      "material": {"density": 0.2, "young": 1e5, "thickness": 0.001}}],
    "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0]},
                  {"type": "sphere", "center": [5, 0, 0], "radius": 0.1}]})");
  const Model model = build_model(scene);
  auto solver = make_solver(scene.solver, model);
  State state = initial_state(model);
  StepReport report;
  for (int f = 0; f < scene.frames; ++f) report = solver->step(model, state, step_options(scene, 1));
  const auto& contacts = solver->step_data().contacts;
  // Every particle near the plane, none near the far sphere.
  EXPECT_EQ(contacts.size(), model.particle_count());
  EXPECT_EQ(report.contacts, contacts.size());
  for (std::size_t k = 0; k < contacts.size(); ++k) {
    EXPECT_EQ(contacts[k].collider, 0u);
    if (k > 0) EXPECT_LT(contacts[k - 1].particle, contacts[k].particle);
  }
  for (const Vec3& x : state.position) EXPECT_GE(x.y(), -1e-12);
}

}  // namespace
}  // namespace taut
