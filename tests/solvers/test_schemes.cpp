// Iteration schemes: convergence toward the converged step, acceleration, colouring, threads.
#include "solvers/pbd/position_based_solver.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <set>

using namespace taut;

namespace {

// One frame from the initial state with the given solver block; returns the positions.
std::vector<Vec3> one_frame(const SceneDesc& base, const std::string& scheme, int iterations, const std::string& chebyshev,
                            int threads = 1) {
  SceneDesc scene = base;
  scene.solver.scheme = scheme;
  scene.solver.chebyshev = chebyshev != "false";
  scene.solver.chebyshev_auto = chebyshev == "auto";
  if (scene.solver.chebyshev && !scene.solver.chebyshev_auto) scene.solver.chebyshev_rho = std::stod(chebyshev);
  const Model model = build_model(scene);
  auto solver = make_solver(scene.solver, model);
  State state = initial_state(model);
  StepOptions options;
  options.dt = scene.dt;
  options.substeps = scene.solver.substeps;
  options.iterations = iterations;
  options.threads = threads;
  solver->step(model, state, options);
  return state.position;
}

double distance(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += (a[i] - b[i]).squaredNorm();
  return std::sqrt(s);
}

// Small versions of the built-in scenes: a 16 x 16 cloth held at two corners and the rope.
// hanging_cloth as these tests were written for: one step per frame, 10 iterations.
SceneDesc small_cloth() {
  return load_scene("hanging_cloth", {"objects.0.resolution=[16,16]", "solver.substeps=1", "solver.iterations=10"});
}
SceneDesc rope() { return load_scene("rope"); }

const char* all_schemes[] = {"gauss-seidel", "colored-gauss-seidel", "symmetric-gauss-seidel",
                             "colored-symmetric-gauss-seidel", "jacobi"};

}  // namespace

// Every scheme is a convergent fixed-point iteration for the same step: more iterations bring it
// closer to the converged answer (reference: 4000 Gauss-Seidel iterations).
TEST(Schemes, EverySchemeConvergesTowardTheConvergedStep) {
  for (const SceneDesc& scene : {small_cloth(), rope()}) {
    const auto reference = one_frame(scene, "gauss-seidel", 4000, "false");
    for (const char* scheme : all_schemes)
      for (const char* chebyshev : {"false", "auto"}) {
        const double e5 = distance(one_frame(scene, scheme, 5, chebyshev), reference);
        const double e40 = distance(one_frame(scene, scheme, 40, chebyshev), reference);
        EXPECT_LT(e40, 0.9 * e5) << scene.name << " " << scheme << " chebyshev=" << chebyshev;
      }
  }
}

// Chebyshev acceleration (Wang 2015) reaches plain Gauss-Seidel's / Jacobi's 20-iteration error
// in fewer iterations (counted iterations, same scheme underneath).
TEST(Schemes, ChebyshevNeedsFewerIterations) {
  for (const SceneDesc& scene : {small_cloth(), rope()}) {
    const auto reference = one_frame(scene, "gauss-seidel", 4000, "false");
    for (const char* scheme : {"gauss-seidel", "jacobi", "symmetric-gauss-seidel"}) {
      const double target = distance(one_frame(scene, scheme, 20, "false"), reference);
      int needed = 0;
      for (int k = 1; k <= 20 && needed == 0; ++k)
        if (distance(one_frame(scene, scheme, k, "auto"), reference) <= target) needed = k;
      EXPECT_GT(needed, 0) << scene.name << " " << scheme;
      EXPECT_LT(needed, 20) << scene.name << " " << scheme;
      RecordProperty(scene.name + "_" + scheme, needed);
    }
  }
}

// Symmetric Gauss-Seidel does a forward and a backward sweep per iteration, so per iteration it
// must do at least as well as one forward sweep. (Per sweep it gains little here: with colour
// ordering the backward sweep starts on the colour the forward sweep just finished.)
TEST(Schemes, SymmetricGaussSeidelPerIteration) {
  const SceneDesc scene = rope();
  const auto reference = one_frame(scene, "gauss-seidel", 4000, "false");
  for (int k : {10, 40}) {
    const double gs = distance(one_frame(scene, "gauss-seidel", k, "false"), reference);
    const double sgs = distance(one_frame(scene, "symmetric-gauss-seidel", k, "false"), reference);
    EXPECT_LE(sgs, gs * (1 + 1e-9)) << k;
  }
}

TEST(Coloring, NoTwoConstraintsOfAColourShareAParticle) {
  const Model model = build_model(load_scene("drape"));
  auto check = [&](const auto& batch, const char* name) {
    ASSERT_GT(batch.color_count(), 1u) << name;
    EXPECT_FALSE(batch.has_overflow) << name;
    EXPECT_EQ(std::size_t(batch.color_begin.back()), batch.size()) << name;
    for (std::size_t c = 0; c < batch.color_count(); ++c) {
      std::set<Index> seen;
      for (Index j = batch.color_begin[c]; j < batch.color_begin[c + 1]; ++j)
        for (Index i : batch.particles[j]) EXPECT_TRUE(seen.insert(i).second) << name << " colour " << c;
    }
  };
  check(model.distance, "distance");
  check(model.bending, "bending");
  // A regular grid needs few colours: distance <= 8, bending <= 20 for this checkerboard mesh.
  EXPECT_LE(model.distance.color_count(), 8u);
  EXPECT_LE(model.bending.color_count(), 20u);
}

// Constraints of one colour touch disjoint particles, so their order -- and hence the thread
// count -- cannot change the result: frames are bit-identical for 1, 2 and 4 threads (issue 14
// item 8: what a CI machine's core count might be), and the coloured sweep equals the serial
// sweep bit for bit. Four threads on a two-core machine still split every colour four ways.
TEST(Schemes, BitIdenticalForAnyThreadCount) {
  // drape: a static sphere; sphere_sweep: moving sphere and capsule (in contact by frame 30);
  // torus_drape: a mesh collider (the cloth lands on it by frame 30).
  for (const auto& [name, frames] : {std::pair{"drape", 5}, std::pair{"sphere_sweep", 30}, std::pair{"torus_drape", 30}}) {
  SCOPED_TRACE(name);
  // 64 x 64 = 4096 particles: large enough that the solver really uses every thread.
  const SceneDesc scene = load_scene(name, {"objects.0.resolution=[64,64]"});
  auto run = [&](const std::string& scheme, int threads) {
    SceneDesc s = scene;
    s.solver.scheme = scheme;
    const Model model = build_model(s);
    auto solver = make_solver(s.solver, model);
    State state = initial_state(model);
    StepOptions options;
    options.dt = s.dt;
    options.substeps = s.solver.substeps;
    options.iterations = s.solver.iterations;
    options.threads = threads;
    for (int f = 0; f < frames; ++f) solver->step(model, state, options);
    if (frames > 5) {
      EXPECT_GT(solver->step_data().contacts.size(), 0u);
    }
    return state.position;
  };
  auto same_bits = [](const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(Vec3)) == 0;
  };
  const auto serial = run("gauss-seidel", 1);
  EXPECT_TRUE(same_bits(serial, run("colored-gauss-seidel", 1)));
  for (int threads : {2, 4}) {
    SCOPED_TRACE(threads);
    EXPECT_TRUE(same_bits(serial, run("colored-gauss-seidel", threads)));
  }
  for (const char* scheme : {"colored-symmetric-gauss-seidel", "jacobi"}) {
    SCOPED_TRACE(scheme);
    const auto one = run(scheme, 1);
    EXPECT_TRUE(same_bits(one, run(scheme, 2)));
    EXPECT_TRUE(same_bits(one, run(scheme, 4)));
  }
  }
}
