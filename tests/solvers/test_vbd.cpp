// Vertex block descent against Newton's step from the same start state: spring cloth and tet
// boxes of each material; monotone G; colouring; bit-identical results across thread counts.
#include "solvers/reference_step.hpp"
#include "solvers/vbd/vbd_solver.hpp"
#include "test_util.hpp"

#include <taut/error.hpp>

#include <gtest/gtest.h>

#include <cstdio>
#include <set>

using namespace taut;
using namespace taut::test;

namespace {

const char* spring_cloth = R"({"dt": 0.016666666666666666, "frames": 1,
  "solver": {"name": "vbd", "iterations": 10},
  "objects": [{"type": "cloth", "size": 1, "resolution": 12, "bending": "none",
    "material": {"young": 1e6, "thickness": 1e-3, "density": 0.2},
    "pin": {"indices": [132, 143]}}]})";

std::string box_scene(const std::string& material) {
  return R"({"dt": 0.016666666666666666, "frames": 1, "solver": {"name": "vbd", "iterations": 10},
    "objects": [{"type": "box", "size": [0.3, 0.3, 0.3], "cells": [2, 2, 2],
      "material": {"model": ")" + material + R"(", "young": 1e5, "poisson": 0.3},
      "pin": {"box_min": [-1, 0.149, -1], "box_max": [1, 0.151, 1]}}]})";
}

// Runs `iterations` sweeps from `start`, checks G never increases and returns the trace.
Trace vbd_trace(const SceneDesc& scene, const Model& model, const State& start, int iterations,
                const std::vector<Vec3>& reference, const char* label) {
  VertexBlockDescentSolver vbd(scene.solver, model);
  const Trace t = trace_step(vbd, model, start, scene.dt, iterations, reference);
  EXPECT_EQ(t.error.size(), std::size_t(iterations) + 1);
  // Every vertex step backtracks on G restricted to x_i, and a colour's vertices share no
  // element, so each sweep is a sum of local decreases: G is monotone up to round-off. Once a
  // vertex's predicted decrease is below 1e-12 of its local G the solver takes the full step
  // unchecked (differences there are round-off), so G may rise by that much at convergence.
  for (std::size_t k = 1; k < t.G.size(); ++k)
    EXPECT_LE(t.G[k], t.G[k - 1] + 1e-12 * std::abs(t.G[k - 1])) << label << ": G increased at sweep " << k;
  EXPECT_LT(t.G.back(), t.G.front()) << label;
  return t;
}

}  // namespace

// Block coordinate descent with exact block minimisation near x* is a linear iteration (block
// Gauss-Seidel on H(x*)), so the error decays as rho^k with rho < 1 the spectral radius of its
// iteration matrix. On this stiff spring cloth rho is close to 1 (measured 0.983 over sweeps
// 20..100 and 0.994 over 1000..2000, the smooth modes last): 1500 sweeps reach 1e-6 (measured
// 2e-8 after 1000, 770 sweeps to 1e-6). The paper's plain step (no line search) converges alike.
// Chebyshev acceleration (paper sec. 3.8) with rho = the measured early rate reaches 1e-6 in
// fewer sweeps (it gives up monotone G, so only its error is checked).
TEST(Vbd, SpringClothConvergesToNewtonStep) {
  SceneDesc scene = scene_from_json(spring_cloth);
  const Model model = build_model(scene);
  const State start = moving_state(model, scene, 10);
  const auto reference = newton_step(model, start, scene.dt);
  const int n = 1500;
  const Trace t = vbd_trace(scene, model, start, n, reference, "spring cloth");
  const Real rho = rate(t, 20, 100);
  std::printf("vbd spring cloth: error %.3g after 0, %.3g after 100, %.3g after 1000, %.3g after %d; rate %.4f (20..100), %.4f (1000..1500)\n",
              t.error[0], t.error[100], t.error[1000], t.error[n], n, rho, rate(t, 1000, 1500));
  EXPECT_LT(rho, 1.0);
  EXPECT_LT(t.error[n], 1e-6);
  SceneDesc plain = scene;
  plain.solver.line_search = false;
  VertexBlockDescentSolver paper(plain.solver, model);
  const Trace tn = trace_step(paper, model, start, scene.dt, n, reference);
  std::printf("vbd without line search: error %.3g after 100, %.3g after 1000, %.3g after %d\n", tn.error[100], tn.error[1000], tn.error[n], n);
  EXPECT_LT(tn.error[n], 1e-6);
  scene.solver.chebyshev = true;
  scene.solver.chebyshev_rho = rho;
  VertexBlockDescentSolver fast(scene.solver, model);
  const Trace tf = trace_step(fast, model, start, scene.dt, 500, reference);
  const int np = t.iterations_to(1e-6), nf = tf.iterations_to(1e-6);
  std::printf("vbd 1e-6 on the spring cloth: plain %d sweeps, chebyshev (rho %.4f) %d\n", np, rho, nf);
  ASSERT_GT(np, 0);
  ASSERT_GT(nf, 0);
  EXPECT_LT(nf, np);
}

TEST(Vbd, TetBoxesConvergeToNewtonStep) {
  for (const char* material : {"stvk", "neo-hookean", "corotated"}) {
    const SceneDesc scene = scene_from_json(box_scene(material));
    const Model model = build_model(scene);
    const State start = moving_state(model, scene, 10);
    const auto reference = newton_step(model, start, scene.dt);
    const int n = 300;
    const Trace t = vbd_trace(scene, model, start, n, reference, material);
    std::printf("vbd %s box: error %.3g after 0, %.3g after 10, %.3g after %d; rate %.4f\n", material, t.error[0],
                t.error[10], t.error[n], n, rate(t, 10, 50));
    EXPECT_LT(t.error[n], 1e-6) << material;
  }
}

// The colouring: no two vertices of one element share a colour, every free vertex has one.
TEST(Vbd, ColouringSeparatesEveryElement) {
  const SceneDesc scene = scene_from_json(box_scene("neo-hookean"));
  const Model model = build_model(scene);
  VertexBlockDescentSolver vbd(scene.solver, model);
  std::vector<int> color(model.particle_count(), -1);
  std::size_t coloured = 0;
  for (std::size_t c = 0; c < vbd.color_count(); ++c) {
    Index count;
    const Index* v = vbd.color_vertices(c, count);
    for (Index k = 0; k < count; ++k) color[v[k]] = int(c);
    coloured += std::size_t(count);
  }
  std::size_t free = 0;
  for (std::size_t i = 0; i < model.particle_count(); ++i) free += model.inverse_mass[i] > 0;
  EXPECT_EQ(coloured, free);
  ASSERT_GT(vbd.color_count(), 1u);
  for (const auto& p : model.tets[0].particles)
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b)
        if (color[p[a]] >= 0 && color[p[b]] >= 0) {
          EXPECT_NE(color[p[a]], color[p[b]]);
        }
}

// Two and four threads split each colour; the result must equal one thread's bit for bit (a
// cloth large enough, 48 x 48 = 2304 vertices, that the solver does use four threads: it takes
// at most one thread per 512 vertices).
TEST(Vbd, BitIdenticalAcrossThreadCounts) {
  const SceneDesc scene = scene_from_json(R"({"dt": 0.016666666666666666, "frames": 3,
    "solver": {"name": "vbd", "iterations": 5},
    "objects": [{"type": "cloth", "size": 1, "resolution": 48,
      "material": {"young": 1e5, "thickness": 1e-3, "density": 0.2},
      "pin": {"indices": [2256, 2303]}}]})");
  const Model model = build_model(scene);
  std::vector<State> out;
  for (int threads : {1, 2, 4}) {
    VertexBlockDescentSolver vbd(scene.solver, model);
    State s = initial_state(model);
    StepOptions options = step_options(scene);
    options.threads = threads;
    for (int f = 0; f < scene.frames; ++f) vbd.step(model, s, options);
    EXPECT_EQ(vbd.last_threads(), threads);
    out.push_back(s);
  }
  bool moved = false;
  for (std::size_t i = 0; i < model.particle_count(); ++i) {
    for (std::size_t t = 1; t < out.size(); ++t)
      for (int k = 0; k < 3; ++k) ASSERT_EQ(out[0].position[i][k], out[t].position[i][k]) << "particle " << i << ", run " << t;
    moved = moved || (out[0].position[i] - model.rest_position[i]).norm() > 1e-3;
  }
  EXPECT_TRUE(moved);
}

// Every start option converges to the same step (the minimiser does not depend on the start).
TEST(Vbd, InitialGuessesReachTheSameStep) {
  SceneDesc scene = scene_from_json(box_scene("stvk"));
  const Model model = build_model(scene);
  const State start = moving_state(model, scene, 10);
  const auto reference = newton_step(model, start, scene.dt);
  for (const char* guess : {"previous", "inertia", "lower-potential", "adaptive"}) {
    scene.solver.initial_guess = guess;
    VertexBlockDescentSolver vbd(scene.solver, model);
    const Trace t = trace_step(vbd, model, start, scene.dt, 300, reference);
    EXPECT_LT(t.error.back(), 1e-6) << guess;
  }
}

// Hard constraints are refused; colliders are taken (the contact barrier: tests/solvers/test_contact.cpp).
TEST(Vbd, RefusesHardConstraintsTakesColliders) {
  const SceneDesc hard = scene_from_json(R"({"solver": {"name": "vbd"}, "objects": [{"type": "rope", "pin": {"indices": [0]}}]})");
  EXPECT_THROW(make_solver(hard.solver, build_model(hard)), InputError);
  const SceneDesc contact = scene_from_json(R"({"solver": {"name": "vbd"}, "colliders": [{"type": "plane"}],
                               "objects": [{"type": "rope", "material": {"stretch_compliance": 1e-6}}]})");
  EXPECT_NO_THROW(make_solver(contact.solver, build_model(contact)));
}
