// The contact barrier between bodies of the energy-based solvers (src/collision/barrier.hpp,
// IncrementalPotential::surface_contacts): each pair's barrier and lagged friction against
// finite differences, G's gradient with them, and newton on a cloth dropped onto a pinned cloth:
// no crossing triangles and a positive distance at every frame, at rest at the end, the same bits
// on 1 and 2 threads, and taut compare's Newton reference with contact against xpbd and the
// other energy solvers; quasi-newton, vbd and projective on the same scene (no crossing, a
// restart's bits, vbd's bits on 1 and 2 threads).
#include <gtest/gtest.h>

#include <taut/compare.hpp>
#include <taut/taut.hpp>

#include "collision/barrier.hpp"
#include "collision/body_contact.hpp"
#include "fd_check.hpp"
#include "solvers/vbd/vbd_solver.hpp"

#include <Eigen/Eigenvalues>

#include <random>

namespace taut {
namespace {

using namespace collision;

std::array<Vec3, 4> unpack(const Eigen::VectorXd& v) {
  return {Vec3(v.segment<3>(0)), Vec3(v.segment<3>(3)), Vec3(v.segment<3>(6)), Vec3(v.segment<3>(9))};
}

// One pair's terms (barrier + friction, Hessian unprojected) against central differences, for a
// vertex over a face and two crossing edges within dhat of each other, the slip below and above
// the friction's smoothing length. Tolerance: steps of 1e-7 m against dhat = 0.01 m and slips of
// 1e-3..3e-2 m: truncation (1e-7 / 1e-3)^2 ~ 1e-8 of the terms, 1e-5 relative leaves room for the
// barrier's 1/d growth at d ~ dhat / 3.
TEST(BodyBarrier, PairTermsMatchFiniteDifferences) {
  const Real dhat = 0.01, slip = 0.004;
  for (int kind = 0; kind < 2; ++kind)
    for (Real move : {0.001, 0.02}) {
      SurfaceContact c;
      c.particles = {0, 1, 2, 3};
      c.kind = kind == 0 ? SurfaceContactKind::vertex_triangle : SurfaceContactKind::edge_edge;
      c.distance = dhat + (kind == 1 ? 0.001 : 0.0);  // edge-edge: rope radii 0.001 in all
      std::array<Vec3, 4> start;
      if (kind == 0) start = {Vec3(0.1, 0.006, 0.2), Vec3(0, 0, 0), Vec3(0.5, 0, 0.1), Vec3(0.1, 0, 0.6)};
      else start = {Vec3(-0.3, 0.007, 0.05), Vec3(0.3, 0.008, -0.02), Vec3(0.02, 0, -0.3), Vec3(-0.04, 0, 0.3)};
      Real d0;
      const SurfaceBarrierPair pair = lag_surface_pair(c, dhat, 50.0, 0.4, start, d0);
      ASSERT_GT(d0, 0);
      ASSERT_LT(d0, dhat);
      ASSERT_GT(pair.mu_lambda, 0);
      // x: the start moved tangentially by `move` (the vertex / the first edge) and 2 mm closer.
      Eigen::VectorXd x0(12);
      for (int k = 0; k < 4; ++k) x0.segment<3>(3 * k) = start[std::size_t(k)];
      x0.segment<3>(0) += Vec3(move, -0.002, 0.3 * move);
      if (kind == 1) x0.segment<3>(3) += Vec3(move, -0.002, 0.3 * move);
      auto energy = [&](const Eigen::VectorXd& v) {
        return surface_pair_terms(pair, dhat, slip, unpack(v), start, nullptr, nullptr, false);
      };
      auto gradient = [&](const Eigen::VectorXd& v) {
        Vec12 g;
        surface_pair_terms(pair, dhat, slip, unpack(v), start, &g, nullptr, false);
        return Eigen::VectorXd(g);
      };
      Vec12 g;
      Mat12 H;
      const Real e = surface_pair_terms(pair, dhat, slip, unpack(x0), start, &g, &H, false);
      ASSERT_TRUE(std::isfinite(e));
      test::expect_gradient_matches(energy, g, x0, 1e-5);
      test::expect_jacobian_matches(gradient, H, x0, 1e-5);
      // The projected Hessian: PSD, and equal to the exact one where that is PSD already.
      Mat12 P;
      surface_pair_terms(pair, dhat, slip, unpack(x0), start, &g, &P, true);
      EXPECT_GE(Eigen::SelfAdjointEigenSolver<Mat12>(P).eigenvalues().minCoeff(), -1e-9 * P.norm());
      // One particle's terms (VBD's vertex block, projective's force): the full terms' segment
      // and diagonal block, to round-off, and the same energy.
      for (int a = 0; a < 4; ++a) {
        Vec3 ga;
        Mat3 Ha;
        const Real ea = surface_pair_vertex_terms(pair, dhat, slip, unpack(x0), start, a, &ga, &Ha);
        EXPECT_EQ(ea, e);
        EXPECT_LE((ga - g.segment<3>(3 * a)).norm(), 1e-13 * g.norm()) << "slot " << a;
        EXPECT_LE((Ha - H.block<3, 3>(3 * a, 3 * a)).norm(), 1e-13 * H.norm()) << "slot " << a;
        EXPECT_EQ(surface_pair_vertex_terms(pair, dhat, slip, unpack(x0), start, a, nullptr, nullptr), e);
      }
    }
}

// Conservative advancement never passes the level: along a straight approach the pair's distance
// at the returned t is at least the level, and within 1% of the gap above it (the stop rule).
TEST(BodyBarrier, TimeOfImpactIsConservative) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<Real> u(-1, 1);
  int bounded = 0;
  for (int trial = 0; trial < 300; ++trial) {
    SurfaceBarrierPair pair{{0, 1, 2, 3}, trial % 2 ? SurfaceContactKind::edge_edge : SurfaceContactKind::vertex_triangle,
                            0, 1, 0, {}, Vec3::UnitY()};
    std::array<Vec3, 4> x, dx;
    for (int k = 0; k < 4; ++k) {
      x[std::size_t(k)] = Vec3(u(rng), u(rng), u(rng));
      dx[std::size_t(k)] = 2 * Vec3(u(rng), u(rng), u(rng));
    }
    const Real d0 = surface_pair_distance(pair, x);
    const Real level = 0.1 * d0;
    const Real t = surface_time_of_impact(pair, x, dx, level);
    // Dense sampling of [0, t]: never below the level.
    std::array<Vec3, 4> p;
    Real lowest = 1e300;
    for (int s = 0; s <= 2000; ++s) {
      for (std::size_t k = 0; k < 4; ++k) p[k] = x[k] + (t * s / 2000) * dx[k];
      lowest = std::min(lowest, surface_pair_distance(pair, p));
    }
    EXPECT_GE(lowest, level * (1 - 1e-12)) << "trial " << trial;
    if (t < 1) {
      for (std::size_t k = 0; k < 4; ++k) p[k] = x[k] + t * dx[k];
      EXPECT_LE(surface_pair_distance(pair, p) - level, 0.01 * (d0 - level) + 1e-12) << "trial " << trial;
      ++bounded;
    }
  }
  EXPECT_GT(bounded, 20);
}

// G with the pairs between bodies: its gradient against central differences of G, through the
// set_step(State) path (the collide stage's own detection), at a state where the sheet lies within
// the barrier's reach of the net.
TEST(BodyBarrier, PotentialGradientIncludesThePairs) {
  SceneDesc scene = load_scene("cloth_on_cloth", {"objects.0.resolution=[4,4]", "objects.1.resolution=[3,3]",
                                                  "objects.1.center=[0.02,0.304,0.01]"});
  const Model model = build_model(scene);
  IncrementalPotential G(model);
  State state = initial_state(model);
  G.set_step(state, scene.dt / scene.solver.substeps);
  ASSERT_FALSE(G.surface_contacts().empty());
  // Some pair acts (d < dhat) at x_n.
  int acting = 0;
  for (const SurfaceBarrierPair& p : G.surface_contacts()) {
    const auto& q = p.particles;
    acting += surface_pair_distance(p, {state.position[std::size_t(q[0])], state.position[std::size_t(q[1])],
                                        state.position[std::size_t(q[2])], state.position[std::size_t(q[3])]}) <
              model.contact.thickness;
  }
  ASSERT_GT(acting, 0);
  std::vector<Index> free;
  for (std::size_t i = 0; i < model.particle_count(); ++i)
    if (G.dof(Index(i)) >= 0) free.push_back(Index(i));
  Eigen::VectorXd x0(G.dofs());
  for (Index i : free) x0.segment<3>(G.dof(i)) = state.position[std::size_t(i)];
  std::vector<Vec3> x = state.position;
  auto value = [&](const Eigen::VectorXd& v) {
    for (Index i : free) x[std::size_t(i)] = v.segment<3>(G.dof(i));
    return G.value(x);
  };
  Eigen::VectorXd g;
  G.gradient(state.position, g);
  // The same with the pairs left out differs: the check sees them.
  IncrementalPotential without(model);
  SceneDesc bare = scene;
  bare.contact.reset();
  const Model bare_model = build_model(bare);
  IncrementalPotential G_bare(bare_model);
  G_bare.set_step(state, scene.dt / scene.solver.substeps);
  Eigen::VectorXd g_bare;
  G_bare.gradient(state.position, g_bare);
  EXPECT_GT((g - g_bare).norm(), 1e-6 * g.norm());
  test::expect_gradient_matches(value, g, x0, 1e-5);
}

// Crossing triangle pairs (the exact test of --check-intersections) and the smallest distance
// between the two cloths' primitives (every vertex-triangle and edge-edge pair, brute force).
Real closest_between(const Model& model, const std::vector<Vec3>& x) {
  const ContactSurface& s = model.contact;
  Real best = 1e300;
  for (std::size_t v = 0; v < s.vertices.size(); ++v)
    for (std::size_t t = 0; t < s.triangles.size(); ++t) {
      if (s.vertex_object[v] == s.triangle_object[t]) continue;
      const auto& tri = s.triangles[t];
      best = std::min(best, std::sqrt(point_triangle_distance2(x[std::size_t(s.vertices[v])], x[std::size_t(tri[0])],
                                                              x[std::size_t(tri[1])], x[std::size_t(tri[2])])));
    }
  for (std::size_t a = 0; a < s.edges.size(); ++a)
    for (std::size_t b = 0; b < s.edges.size(); ++b) {
      if (s.edge_object[a] >= s.edge_object[b]) continue;
      const auto &e = s.edges[a], &f = s.edges[b];
      best = std::min(best, std::sqrt(segment_segment_distance2(x[std::size_t(e[0])], x[std::size_t(e[1])],
                                                                x[std::size_t(f[0])], x[std::size_t(f[1])])));
    }
  return best;
}

Real lowest(const State& s, const ObjectRange& o) {
  Real y = 1e300;
  for (Index i = o.first_particle; i < o.first_particle + o.particle_count; ++i) y = std::min(y, s.position[std::size_t(i)].y());
  return y;
}

// newton on cloth_on_cloth: the sheet lands on the net and stays on it; at every frame no two
// triangles cross and the closest pair of the two cloths is apart; without `contact` it falls
// through (so the checks can fail).
// A coarser cloth_on_cloth (138 particles) keeps the suite quick; the full scene runs in the CLI test.
const std::vector<std::string> coarse = {"objects.0.resolution=[10,10]", "objects.1.resolution=[5,5]"};
std::vector<std::string> with(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

TEST(BodyBarrierScenes, NewtonClothOnClothDoesNotCross) {
  SceneDesc scene = load_scene("cloth_on_cloth", with(coarse, {"frames=40"}));
  const Model model = build_model(scene);
  auto solver = make_solver(scene.solver, model);
  State state = initial_state(model);
  const StepOptions options = step_options(scene, 1);
  BodyContactScratch scratch;
  Real closest = 1e300;
  std::size_t most = 0;
  int unconverged = 0;
  for (int f = 1; f <= scene.frames; ++f) {
    const StepReport report = step_frame(*solver, model, state, options);
    ASSERT_EQ(report.status, StepStatus::ok) << "frame " << f;
    unconverged += (report.warnings & warning_not_converged) != 0;
    most = std::max(most, report.vertex_triangle_contacts + report.edge_edge_contacts);
    EXPECT_EQ(count_crossing_triangles(model, state.position, scratch), 0u) << "frame " << f;
    const Real d = closest_between(model, state.position);
    EXPECT_GT(d, 0) << "frame " << f;
    closest = std::min(closest, d);
  }
  EXPECT_GT(most, 50u) << "the sheet never reached the net";
  EXPECT_LT(closest, model.contact.thickness) << "the barrier never acted";
  // Measured regression value: the impact frame (11) stops above the tolerance (|grad G| 0.49 of
  // its start: the line search stalls there; open); every other frame converges.
  EXPECT_LE(unconverged, 1);
  EXPECT_GT(lowest(state, model.objects[1]), lowest(state, model.objects[0])) << "the sheet went through";
  scene.contact.reset();
  const Model bare = build_model(scene);
  auto free_solver = make_solver(scene.solver, bare);
  State through = initial_state(bare);
  for (int f = 1; f <= scene.frames; ++f) step_frame(*free_solver, bare, through, options);
  EXPECT_LT(lowest(through, bare.objects[1]), lowest(through, bare.objects[0]))
      << "without contact the sheet should pass through the net";
}

// At rest: a sheet lying on the net under heavy damping comes to rest in contact: the motion per
// frame decays, and ends below the creep that IPC's smoothed static friction allows (slip speeds
// below friction_velocity eps_v = 1e-3 m/s are its static regime: eps_v dt a frame).
TEST(BodyBarrierScenes, NewtonContactComesToRest) {
  const SceneDesc scene = load_scene("cloth_on_cloth", with(coarse, {"damping=20", "frames=60", "objects.1.center=[0.02,0.31,0.01]"}));
  const Model model = build_model(scene);
  auto solver = make_solver(scene.solver, model);
  State state = initial_state(model);
  const StepOptions options = step_options(scene, 1);
  std::vector<Real> motion;
  for (int f = 1; f <= scene.frames; ++f) {
    const std::vector<Vec3> before = state.position;
    const StepReport report = step_frame(*solver, model, state, options);
    ASSERT_EQ(report.status, StepStatus::ok);
    Real moved = 0;
    for (std::size_t i = 0; i < before.size(); ++i) moved = std::max(moved, (state.position[i] - before[i]).norm());
    motion.push_back(moved);
  }
  EXPECT_LT(motion.back(), 0.5 * motion[29]) << "the motion does not decay";
  EXPECT_LT(motion.back(), scene.solver.friction_velocity * scene.dt) << "still moving";
  EXPECT_LT(closest_between(model, state.position), model.contact.thickness) << "not in contact";
  EXPECT_GT(closest_between(model, state.position), 0);
}

// The same bits on 1 and 2 threads (pairs are assembled in the collide stage's order).
TEST(BodyBarrierScenes, NewtonBitwiseIdenticalOnOneAndTwoThreads) {
  const SceneDesc scene = load_scene("cloth_on_cloth", with(coarse, {"frames=20"}));
  const Model model = build_model(scene);
  State one = initial_state(model), two = one;
  auto s1 = make_solver(scene.solver, model), s2 = make_solver(scene.solver, model);
  std::size_t most = 0;
  for (int f = 1; f <= scene.frames; ++f) {
    const StepReport r = step_frame(*s1, model, one, step_options(scene, 1));
    step_frame(*s2, model, two, step_options(scene, 2));
    most = std::max(most, r.vertex_triangle_contacts + r.edge_edge_contacts);
  }
  EXPECT_GT(most, 0u);
  for (std::size_t i = 0; i < one.position.size(); ++i) {
    ASSERT_EQ(one.position[i], two.position[i]) << "particle " << i;
    ASSERT_EQ(one.velocity[i], two.velocity[i]) << "particle " << i;
  }
}

// taut compare with contact: the Newton reference converges at every frame, and xpbd's errors
// against it are finite and measured (not zero: xpbd keeps thickness apart where newton's barrier
// rests within it).
TEST(BodyBarrierScenes, CompareNewtonReferenceWithContact) {
  CompareOptions o;
  o.scene = "cloth_on_cloth";
  // Isometric bending, so that projective takes the scene too.
  o.overrides = with(coarse, {"objects.1.center=[0.02,0.31,0.01]", "dt=0.008333333333333333", "objects.0.bending=\"isometric\"",
                              "objects.1.bending=\"isometric\""});
  o.solvers = {"xpbd", "quasi-newton", "vbd", "projective"};
  o.iterations = {5, 50};
  o.frames = 6;
  const CompareResult r = run_compare(o);
  for (const auto& rf : r.reference_frames) {
    ASSERT_TRUE(rf.relative_gradient.has_value());
    EXPECT_LE(*rf.relative_gradient, r.scene.solver.tolerance) << "frame " << rf.frame;
  }
  ASSERT_EQ(r.rows.size(), 48u);
  for (const auto& row : r.rows) {
    ASSERT_TRUE(row.rel_error && row.G && row.grad_norm) << row.solver << ", frame " << row.frame;
    EXPECT_TRUE(std::isfinite(*row.rel_error) && std::isfinite(*row.G)) << row.solver;
    EXPECT_GT(*row.rel_error, 0) << row.solver;
  }
}

// quasi-newton, vbd and projective on the same cloth_on_cloth: the pairs of newton's G
// (IncrementalPotential) through each solver's own step (quasi-newton's line search, vbd's vertex
// blocks, projective's global step with the pairs' forces), with the same checks: no crossing
// triangle pair and the two cloths apart at every frame, every step ok and finite, the sheet
// on the net. Projective takes no dihedral bending: its cloths bend isometrically.
std::vector<std::string> energy_solver(const std::string& name, const std::vector<std::string>& extra) {
  std::vector<std::string> o = with(coarse, {"solver.name=\"" + name + "\""});
  if (name == "projective") o = with(o, {"objects.0.bending=\"isometric\"", "objects.1.bending=\"isometric\""});
  return with(o, extra);
}
std::string test_name(const ::testing::TestParamInfo<std::string>& info) {
  std::string n = info.param;
  for (char& c : n)
    if (c == '-') c = '_';
  return n;
}

class BodyBarrierSolvers : public ::testing::TestWithParam<std::string> {};

TEST_P(BodyBarrierSolvers, ClothOnClothDoesNotCross) {
  const SceneDesc scene = load_scene("cloth_on_cloth", energy_solver(GetParam(), {"frames=40"}));
  const Model model = build_model(scene);
  auto solver = make_solver(scene.solver, model);
  ASSERT_TRUE(solver->takes_body_contact());
  State state = initial_state(model);
  const StepOptions options = step_options(scene, 1);
  BodyContactScratch scratch;
  Real closest = 1e300;
  std::size_t most = 0;
  for (int f = 1; f <= scene.frames; ++f) {
    const StepReport report = step_frame(*solver, model, state, options);
    ASSERT_EQ(report.status, StepStatus::ok) << "frame " << f;
    for (std::size_t i = 0; i < state.position.size(); ++i)
      ASSERT_TRUE(state.position[i].allFinite() && state.velocity[i].allFinite()) << "frame " << f << ", particle " << i;
    most = std::max(most, report.vertex_triangle_contacts + report.edge_edge_contacts);
    EXPECT_EQ(count_crossing_triangles(model, state.position, scratch), 0u) << "frame " << f;
    const Real d = closest_between(model, state.position);
    EXPECT_GT(d, 0) << "frame " << f;
    closest = std::min(closest, d);
  }
  EXPECT_GT(most, 50u) << "the sheet never reached the net";
  EXPECT_LT(closest, model.contact.thickness) << "the barrier never acted";
  EXPECT_GT(lowest(state, model.objects[1]), lowest(state, model.objects[0])) << "the sheet went through";
}

// A restart with contact between bodies: six frames straight against three, the State copied
// into a fresh solver, three more: the same bits (the pairs are detected anew from the State
// every step; nothing of them survives in a solver). The sheet starts 1 cm above the net, so
// the pairs act within the six frames.
TEST_P(BodyBarrierSolvers, RestartFromACopiedStateIsBitIdentical) {
  const SceneDesc scene = load_scene("cloth_on_cloth", energy_solver(GetParam(), {"objects.1.center=[0.02,0.31,0.01]"}));
  const Model model = build_model(scene);
  const StepOptions options = step_options(scene, 1);
  auto straight = make_solver(scene.solver, model);
  State a = initial_state(model);
  std::size_t most = 0;
  for (int f = 0; f < 6; ++f) {
    const StepReport r = step_frame(*straight, model, a, options);
    ASSERT_EQ(r.status, StepStatus::ok);
    most = std::max(most, r.vertex_triangle_contacts + r.edge_edge_contacts);
  }
  EXPECT_GT(most, 0u);
  auto first = make_solver(scene.solver, model);
  State b = initial_state(model);
  for (int f = 0; f < 3; ++f) step_frame(*first, model, b, options);
  const State copy = b;
  first.reset();
  auto second = make_solver(scene.solver, model);
  State c = copy;
  for (int f = 0; f < 3; ++f) step_frame(*second, model, c, options);
  for (std::size_t i = 0; i < a.position.size(); ++i) {
    ASSERT_EQ(a.position[i], c.position[i]) << "particle " << i;
    ASSERT_EQ(a.velocity[i], c.velocity[i]) << "particle " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(EnergySolvers, BodyBarrierSolvers, ::testing::Values("quasi-newton", "vbd", "projective",
                                                                                       "stable-constrained"),
                         test_name);

// vbd's colour sweep with pairs between bodies: a net of 41 x 41 = 1681 vertices, so that the
// solver does use two threads (at most one per 512 vertices); the vertices in a pair run serially
// after the coloured sweep, so 1 and 2 threads give the same bits. (Checked against the
// mistake: with the vertices in pairs left in the coloured sweep, it fails at particle 4.)
TEST(BodyBarrierScenes, VbdBitwiseIdenticalOnOneAndTwoThreads) {
  const SceneDesc scene = load_scene("cloth_on_cloth", {"objects.0.resolution=[40,40]", "objects.1.resolution=[8,8]",
                                                        "objects.1.center=[0.02,0.31,0.01]", "solver.name=\"vbd\"",
                                                        "solver.iterations=10", "frames=6"});
  const Model model = build_model(scene);
  State one = initial_state(model), two = one;
  auto s1 = make_solver(scene.solver, model), s2 = make_solver(scene.solver, model);
  std::size_t most = 0;
  for (int f = 1; f <= scene.frames; ++f) {
    const StepReport r = step_frame(*s1, model, one, step_options(scene, 1));
    ASSERT_EQ(r.status, StepStatus::ok);
    step_frame(*s2, model, two, step_options(scene, 2));
    most = std::max(most, r.vertex_triangle_contacts + r.edge_edge_contacts);
  }
  EXPECT_EQ(dynamic_cast<const VertexBlockDescentSolver&>(*s2).last_threads(), 2);
  EXPECT_GT(most, 0u);
  for (std::size_t i = 0; i < one.position.size(); ++i) {
    ASSERT_EQ(one.position[i], two.position[i]) << "particle " << i;
    ASSERT_EQ(one.velocity[i], two.velocity[i]) << "particle " << i;
  }
}

// Refusals: the solvers that take `contact` say so (takes_body_contact agrees with the
// registry's list, which refuses before building a solver), and newton's static solve refuses it
// at solver.static.
TEST(BodyBarrier, WhoTakesContact) {
  const SceneDesc scene = parse_scene(R"({"objects": [{"type": "cloth", "material": {"young": 1e5, "poisson": 0.3,
    "thickness": 0.001}}], "contact": {}})", "s.json", ".");
  const Model model = build_model(scene);
  SceneDesc bare_scene = scene;
  bare_scene.contact.reset();
  const Model bare = build_model(bare_scene);
  int checked = 0;
  for (const auto& info : solver_list()) {
    SolverDesc d = scene.solver;
    d.name = info.name;
    bool takes;
    try {
      takes = make_solver(d, bare)->takes_body_contact();
    } catch (const InputError&) {
      continue;  // the solver refuses this cloth for another reason (its elements)
    }
    ++checked;
    bool accepted = true;
    try {
      make_solver(d, model);
    } catch (const InputError& e) {
      accepted = false;
      EXPECT_EQ(e.where(), "solver.name") << info.name;
    }
    EXPECT_EQ(accepted, takes) << info.name;
    EXPECT_EQ(body_contact_solvers().find(info.name) != std::string::npos, takes) << info.name;
  }
  EXPECT_GE(checked, 5);
  SolverDesc d = scene.solver;
  d.name = "newton";
  d.static_solve = true;
  try {
    make_solver(d, model);
    ADD_FAILURE() << "newton static took contact between bodies";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where(), "solver.static");
  }
}

}  // namespace
}  // namespace taut
