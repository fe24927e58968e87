// Adaptive substeps (solver.max_substeps, substep_motion; include/taut/solver.hpp step_substeps
// and step_motion): the motion bound against its closed form for free and kinematic particles,
// moving colliders (translation through a key, rotation) and a deforming mesh; the count a step
// takes, its limit and warning; the step really taking it (a free fall's closed form); and the
// reason for it: a closed shell dropped onto the ground with one substep tangles, with adaptive
// substeps it does not.
#include "collision/body_contact.hpp"
#include "fp_traps.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <unistd.h>

namespace taut {
namespace {

// A two-particle rope (one segment) with `extra` keys at the top level (colliders, gravity).
SceneDesc rope(const std::string& extra = "", const std::string& gravity = "[0, -9.81, 0]",
               const std::string& material = R"({"density": 0.1, "young": 1e6, "radius": 0.002})") {
  return test::scene_from_json(R"({"name": "r", "dt": 0.02, "gravity": )" + gravity + R"(,
    "solver": {"name": "xpbd", "iterations": 4, "substeps": 1, "max_substeps": 64, "substep_motion": 0.004},
    "objects": [{"name": "rope", "type": "rope", "start": [0, 1, 0], "end": [0.1, 1, 0], "segments": 1,
      "material": )" + material + "}]" + extra + "}");
}

// A static sphere beside the rope (at x = 0.17 m, radius 0.05 m): within reach of a particle that
// moves some centimetres in the step, never touched by the rope falling straight down.
const std::string beside = R"(, "colliders": [{"type": "sphere", "center": [0.17, 1, 0], "radius": 0.05}])";

TEST(AdaptiveSubsteps, AFreeParticleMovesItsSpeedAndWhatGravityAdds) {
  const SceneDesc scene = rope(beside);
  const Model model = build_model(scene);
  State state = initial_state(model);
  state.velocity[0] = Vec3(3, 0, 0);
  state.velocity[1] = Vec3(0, -1, 0);
  StepOptions options = step_options(scene, 1);
  const Real dt = 0.02, g = 9.81;
  // The faster particle bounds it: (|v| + |g| dt) dt.
  const Real expected = (3 + g * dt) * dt;
  EXPECT_NEAR(step_motion(model, state, options), expected, 1e-15);
  bool limited = true;
  EXPECT_EQ(step_substeps(model, state, options, &limited), int(std::ceil(expected / 0.004)));  // 16
  EXPECT_FALSE(limited);
  // The limit: max_substeps, and a warning.
  options.max_substeps = 8;
  EXPECT_EQ(step_substeps(model, state, options, &limited), 8);
  EXPECT_TRUE(limited);
  // Never below substeps; off where max_substeps does not exceed it (the scene's count, no warning).
  options.max_substeps = 30;
  options.substeps = 20;
  EXPECT_EQ(step_substeps(model, state, options, &limited), 20);
  EXPECT_FALSE(limited);
  options.max_substeps = 0;
  EXPECT_EQ(step_substeps(model, state, options, &limited), 20);
  // At rest with no gravity: nothing moves, the scene's substeps.
  const SceneDesc still = rope("", "[0, 0, 0]");
  const Model still_model = build_model(still);
  const State rest = initial_state(still_model);
  EXPECT_EQ(step_motion(still_model, rest, step_options(still, 1)), 0);
  EXPECT_EQ(step_substeps(still_model, rest, step_options(still, 1)), 1);
  // Nothing to meet (no collider within reach, no contact between bodies): no bound, the
  // scene's substeps. A sphere 5 m away, a plane 0.5 m below (the particles reach 64 mm):
  for (const std::string& far : {std::string(""),
                                 std::string(R"(, "colliders": [{"type": "sphere", "center": [5, 1, 0], "radius": 0.5}])"),
                                 std::string(R"(, "colliders": [{"type": "plane", "point": [0, 0.5, 0], "normal": [0, 1, 0]}])")}) {
    const SceneDesc alone = rope(far);
    const Model alone_model = build_model(alone);
    State moving = initial_state(alone_model);
    moving.velocity = state.velocity;
    EXPECT_EQ(step_motion(alone_model, moving, step_options(alone, 1)), 0) << far;
  }
  // A plane within reach (5 cm below): the world-frame motion again.
  {
    const SceneDesc floor = rope(R"(, "colliders": [{"type": "plane", "point": [0, 0.95, 0], "normal": [0, 1, 0]}])");
    const Model floor_model = build_model(floor);
    State moving = initial_state(floor_model);
    moving.velocity = state.velocity;
    EXPECT_NEAR(step_motion(floor_model, moving, step_options(floor, 1)), expected, 1e-15);
  }
  // With contact between bodies: the particles against each other, twice the largest motion
  // less the mean velocity (here (1.5, -0.5, 0); gravity is common): 2 |(1.5, 0.5, 0)| dt.
  {
    const SceneDesc bodies = rope(R"(, "contact": {"thickness": 0.004})");
    const Model bodies_model = build_model(bodies);
    State moving = initial_state(bodies_model);
    moving.velocity = state.velocity;
    EXPECT_NEAR(step_motion(bodies_model, moving, step_options(bodies, 1)), 2 * std::sqrt(2.5) * dt, 1e-15);
  }
  // A non-finite velocity: the motion is not finite, the scene's substeps (the step then
  // reports the state non-finite).
  const taut_test::FpTrapsOff traps_off;  // the NaN is the point
  state.velocity[1] = Vec3(std::numeric_limits<Real>::quiet_NaN(), 0, 0);
  options = step_options(scene, 1);
  EXPECT_TRUE(std::isnan(step_motion(model, state, options)));
  EXPECT_EQ(step_substeps(model, state, options, &limited), 1);
  EXPECT_FALSE(limited);
}

// The step takes the count: one step of a free fall from rest is the n-substep semi-implicit
// Euler fall, x = x0 + g h^2 n (n + 1) / 2 with h = dt / n (no damping), for the n that
// step_substeps gives; the report and the stats carry n and the warning.
TEST(AdaptiveSubsteps, TheStepTakesThem) {
  const SceneDesc scene = rope(beside);
  const Model model = build_model(scene);
  State state = initial_state(model);
  for (auto& v : state.velocity) v = Vec3(0, -2, 0);
  const StepOptions options = step_options(scene, 1);
  const int n = step_substeps(model, state, options);
  ASSERT_EQ(n, int(std::ceil((2 + 9.81 * 0.02) * 0.02 / 0.004)));  // 11
  auto solver = make_solver(scene.solver, model);
  const Vec3 x0 = state.position[0];
  const StepReport report = solver->step(model, state, options);
  EXPECT_EQ(report.substeps, n);
  EXPECT_EQ(report.warnings, 0u);
  const Real h = 0.02 / n;
  const Real fall = -2 * 0.02 - 9.81 * h * h * n * (n + 1) / 2;
  EXPECT_NEAR(state.position[0].y() - x0.y(), fall, 1e-12);
  EXPECT_NEAR(state.velocity[0].y(), -2 - 9.81 * 0.02, 1e-11);
  // Limited: the warning in the report and under the stats' name.
  StepOptions few = options;
  few.max_substeps = 2;
  const StepReport capped = solver->step(model, state, few);
  EXPECT_EQ(capped.substeps, 2);
  EXPECT_NE(capped.warnings & warning_substep_limit, 0u);
  EXPECT_EQ(step_warning_names(capped.warnings), std::vector<std::string>{"substep_limit"});
}

// Every solver takes the count: the rope falling as a whole (its spring at rest length, so
// every solver's step is the free fall's) lands where n substeps of the fall put it, n
// = step_substeps, and its report says n.
class EverySolverTakesThem : public ::testing::TestWithParam<std::string> {};

TEST_P(EverySolverTakesThem, AFallOfNSubsteps) {
  // (fast-projection takes hard constraints only: the rope without `young`.)
  SceneDesc scene = GetParam() == "fast-projection" ? rope(beside, "[0, -9.81, 0]", R"({"density": 0.1})") : rope(beside);
  scene.solver.name = GetParam();
  scene.solver.iterations = 20;
  const Model model = build_model(scene);
  State state = initial_state(model);
  for (auto& v : state.velocity) v = Vec3(0, -2, 0);
  const StepOptions options = step_options(scene, 1);
  const int n = step_substeps(model, state, options);
  ASSERT_EQ(n, 11);
  auto solver = make_solver(scene.solver, model);
  const Real y0 = state.position[0].y();
  const StepReport report = solver->step(model, state, options);
  EXPECT_EQ(report.substeps, n);
  const Real h = 0.02 / n;
  // Implicit Euler (newton and the energy solvers) and the PBD family give the same fall for a
  // free body: y = x_n + h v_n + h^2 g each substep. 1e-9 m: the iterative solvers' tolerance.
  EXPECT_NEAR(state.position[0].y() - y0, -2 * 0.02 - 9.81 * h * h * n * (n + 1) / 2, 1e-9);
}

INSTANTIATE_TEST_SUITE_P(Solvers, EverySolverTakesThem,
                         ::testing::Values("pbd", "xpbd", "newton", "projective", "quasi-newton", "fast-projection",
                                           "vbd", "stable-constrained"),
                         [](const auto& info) {
                           std::string name = info.param;
                           for (char& c : name)
                             if (c == '-') c = '_';
                           return name;
                         });

// A moving collider adds its sweep where each particle is: the path of its translation over the
// step (through a key inside the step: the path, not the chord) and its rotation angle times
// the particle's distance from the collider's reference.
TEST(AdaptiveSubsteps, MovingCollidersAddTheirSweep) {
  // A sphere out to x = 0.51 m at 1 m/s and back: over [0.5, 0.52] it moves 10 mm out and 10 mm
  // back (the chord: 0), passing 1 cm below the rope's first particle.
  const SceneDesc there_and_back = rope(R"(, "colliders": [{"type": "sphere", "center": [-0.5, 0.8, 0], "radius": 0.19,
      "motion": [{"time": 0, "translate": [0, 0, 0]}, {"time": 0.51, "translate": [0.51, 0, 0]},
                 {"time": 1.02, "translate": [0, 0, 0]}]}])",
                                        "[0, 0, 0]");
  const Model model = build_model(there_and_back);
  State state = initial_state(model);
  state.time = 0.5;
  EXPECT_NEAR(step_motion(model, state, step_options(there_and_back, 1)), 0.02, 1e-12);
  // A plane turning 90 degrees a second about its point (0, 0, 0), z-axis: a particle r from it
  // sees Theta r, Theta = pi/2 * dt.
  const SceneDesc turning = rope(R"(, "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0],
      "motion": [{"time": 0, "rotate": [0, 0, 0]}, {"time": 1, "rotate": [0, 0, 90]}]}])",
                                 "[0, 0, 0]");
  const Model turning_model = build_model(turning);
  const State at_rest = initial_state(turning_model);
  const Real r = std::max(at_rest.position[0].norm(), at_rest.position[1].norm());  // sqrt(0.1^2 + 1)
  EXPECT_NEAR(step_motion(turning_model, at_rest, step_options(turning, 1)), std::numbers::pi / 2 * 0.02 * r, 1e-12);
  // The same sphere out of reach (at 5 m): nothing.
  const SceneDesc far_away = rope(R"(, "colliders": [{"type": "sphere", "center": [-0.5, -5, 0], "radius": 0.19,
      "motion": [{"time": 0, "translate": [0, 0, 0]}, {"time": 0.51, "translate": [0.51, 0, 0]},
                 {"time": 1.02, "translate": [0, 0, 0]}]}])",
                                  "[0, 0, 0]");
  const Model far_model = build_model(far_away);
  State far_state = initial_state(far_model);
  far_state.time = 0.5;
  EXPECT_EQ(step_motion(far_model, far_state, step_options(far_away, 1)), 0);
  // Held after its last key: no sweep.
  State later = at_rest;
  later.time = 2;
  EXPECT_EQ(step_motion(turning_model, later, step_options(turning, 1)), 0);
}

// A deforming mesh collider: its vertices' longest path over the step (linear between the
// animation frames); a kinematic particle: its target's path.
TEST(AdaptiveSubsteps, DeformingMeshesAndKinematicParticlesMove) {
  const auto dir = std::filesystem::temp_directory_path() / ("taut_adaptive_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  // Two frames at 10 fps, the triangle 0.1 m along x in the second: 1 m/s, 20 mm a step of 0.02 s.
  for (int f = 0; f < 2; ++f) {
    std::ofstream o(dir / ("tri_" + std::to_string(f) + ".obj"));
    const double x = 0.1 * f;
    o << "v " << x << " 0 0\nv " << x + 1 << " 0 0\nv " << x << " 0 1\nf 1 2 3\n";
  }
  const SceneDesc deforming = parse_scene(R"({"name": "d", "dt": 0.02, "gravity": [0, 0, 0],
    "solver": {"name": "xpbd", "max_substeps": 64, "substep_motion": 0.004},
    "objects": [{"name": "rope", "type": "rope", "start": [0, 1, 0], "end": [0.1, 1, 0], "segments": 1}],
    "colliders": [{"type": "mesh", "sequence": "tri_%d.obj", "fps": 10}]})",
                                          (dir / "d.json").string(), dir.string());
  const Model model = build_model(deforming);
  State state = initial_state(model);
  state.time = 0.05;
  EXPECT_NEAR(step_motion(model, state, step_options(deforming, 1)), 0.02, 1e-12);
  // Across the frame at t = 0.1 and past the last frame (held): half the step moves.
  state.time = 0.09;
  EXPECT_NEAR(step_motion(model, state, step_options(deforming, 1)), 0.01, 1e-12);
  std::filesystem::remove_all(dir);

  // A pinned end moved by its control target 30 mm away: the step moves it 30 mm.
  const SceneDesc pinned = test::scene_from_json(R"({"name": "k", "dt": 0.02, "gravity": [0, 0, 0],
    "solver": {"name": "xpbd", "max_substeps": 64, "substep_motion": 0.004},
    "objects": [{"name": "rope", "type": "rope", "start": [0, 1, 0], "end": [0.1, 1, 0], "segments": 1,
      "pin": {"indices": [0]}}])" + beside + "}");
  const Model pinned_model = build_model(pinned);
  State held = initial_state(pinned_model);
  ASSERT_EQ(pinned_model.kinematic.size(), 1u);
  held.controls.kinematic_target[0] += Vec3(0, 0, 0.03);
  EXPECT_NEAR(step_motion(pinned_model, held, step_options(pinned, 1)), 0.03, 1e-15);
  EXPECT_EQ(step_substeps(pinned_model, held, step_options(pinned, 1)), 8);  // ceil(0.03 / 0.004)
}

// Why: the shipped torus surface as a closed shell, dropped from 0.8 m onto the ground with
// self-contact, crosses itself on impact with one substep a frame (it moves some 60 mm in it);
// with adaptive substeps (up to 64, each moving at most the 4 mm thickness) it takes more
// where it falls fast and no triangle pair crosses at any frame.
TEST(AdaptiveSubsteps, AClosedShellDroppedOntoTheGroundDoesNotTangle) {
  auto drop = [](const std::string& solver) {
    return parse_scene(R"({"name": "drop", "dt": 0.016666666666666666, "frames": 40, "gravity": [0, -9.81, 0],
      "solver": )" + solver + R"(,
      "objects": [{"name": "t", "type": "mesh", "file": "torus.obj", "translate": [0, 0.8, 0], "rotate": [60, 0, 20],
        "material": {"density": 0.2, "young": 1e5, "poisson": 0.3, "thickness": 0.001}}],
      "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "friction": 0.5, "margin": 0.003}],
      "contact": {"self": true, "thickness": 0.004, "friction": 0.3}})",
                       "drop.json", TAUT_SOURCE_DIR "/scenes");
  };
  auto most_crossings = [](const SceneDesc& scene, int& most_substeps) {
    const Model model = build_model(scene);
    auto solver = make_solver(scene.solver, model);
    State state = initial_state(model);
    const StepOptions options = step_options(scene, 1);
    collision::BodyContactScratch scratch;
    std::size_t most = 0;
    most_substeps = 0;
    for (int f = 0; f < scene.frames; ++f) {
      const StepReport report = step_frame(*solver, model, state, options);
      EXPECT_EQ(report.status, StepStatus::ok);
      most_substeps = std::max(most_substeps, report.substeps);
      most = std::max(most, collision::count_crossing_triangles(model, state.position, scratch));
    }
    return most;
  };
  int fixed_substeps = 0, adaptive_substeps = 0;
  EXPECT_GT(most_crossings(drop(R"({"name": "xpbd", "iterations": 10, "substeps": 1})"), fixed_substeps), 0u);
  EXPECT_EQ(fixed_substeps, 1);
  EXPECT_EQ(most_crossings(drop(R"({"name": "xpbd", "iterations": 10, "substeps": 1, "max_substeps": 64})"),
                           adaptive_substeps),
            0u);
  EXPECT_GT(adaptive_substeps, 8);
  EXPECT_LT(adaptive_substeps, 64);
}

TEST(AdaptiveSubsteps, BadKeysAreRefused) {
  auto refuses = [](const std::string& solver, const std::string& where, const std::string& extra = "") {
    try {
      test::scene_from_json(R"({"solver": )" + solver + R"(, "objects": [{"type": "rope", "segments": 2}])" + extra + "}");
      ADD_FAILURE() << solver << ": accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(where), std::string::npos) << e.what();
    }
  };
  refuses(R"({"substeps": 4, "max_substeps": 2, "substep_motion": 0.01})", "solver.max_substeps");
  refuses(R"({"max_substeps": 0, "substep_motion": 0.01})", "solver.max_substeps");
  refuses(R"({"max_substeps": 8, "substep_motion": 0})", "solver.substep_motion");
  refuses(R"({"max_substeps": 8, "substep_motion": -1})", "solver.substep_motion");
  refuses(R"({"max_substeps": 8})", "solver.substep_motion");  // no contact block: no default
  // With `contact`, the thickness is the default.
  const SceneDesc with_contact = test::scene_from_json(
      R"({"solver": {"max_substeps": 8}, "objects": [{"type": "cloth", "resolution": [3, 3]}], "contact": {"thickness": 0.003}})");
  EXPECT_EQ(step_options(with_contact, 1).substep_motion, 0.003);
  EXPECT_EQ(step_options(with_contact, 1).max_substeps, 8);
}

}  // namespace
}  // namespace taut
