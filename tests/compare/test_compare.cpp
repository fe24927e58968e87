// taut compare (include/taut/compare.hpp): the measurements themselves, on a small compliant
// rope, and the validation that precedes them.
#include <taut/compare.hpp>
#include <taut/taut.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

namespace taut {
namespace {

CompareOptions small_rope(std::vector<std::string> solvers, std::vector<int> iterations) {
  CompareOptions o;
  o.scene = "rope";
  o.overrides = {"objects.0.segments=8"};
  o.solvers = std::move(solvers);
  o.iterations = std::move(iterations);
  o.frames = 3;
  return o;
}

const CompareRow& row_of(const CompareResult& r, const std::string& solver, int k, int frame) {
  for (const auto& row : r.rows)
    if (row.solver == solver && row.iterations == k && row.frame == frame) return row;
  throw std::runtime_error("no row " + solver + " " + std::to_string(k) + " " + std::to_string(frame));
}

TEST(Compare, XpbdErrorDecreasesWithIterations) {
  const CompareResult r = run_compare(small_rope({"xpbd"}, {5, 20, 200}));
  ASSERT_EQ(r.rows.size(), 9u);
  EXPECT_EQ(r.scene.solver.substeps, 1);  // the rope scene's 2 substeps are overridden
  // Adaptive substeps are switched off the same way, with a note.
  auto adaptive = small_rope({"xpbd"}, {5});
  adaptive.overrides.push_back("solver.max_substeps=8");
  adaptive.overrides.push_back("solver.substep_motion=0.001");
  const CompareResult ra = run_compare(adaptive);
  EXPECT_EQ(ra.scene.solver.max_substeps, 0);
  EXPECT_TRUE(std::any_of(ra.notes.begin(), ra.notes.end(),
                          [](const std::string& n) { return n.find("max_substeps 8 -> off") != std::string::npos; }));
  for (int f = 1; f <= 3; ++f) {
    const CompareRow& a = row_of(r, "xpbd", 5, f);
    const CompareRow& b = row_of(r, "xpbd", 20, f);
    const CompareRow& c = row_of(r, "xpbd", 200, f);
    ASSERT_TRUE(a.rel_error && b.rel_error && c.rel_error);
    EXPECT_LT(*b.rel_error, *a.rel_error) << "frame " << f;
    EXPECT_LT(*c.rel_error, 0.5 * *a.rel_error) << "frame " << f;
    EXPECT_LT(*c.grad_norm, *a.grad_norm) << "frame " << f;
    EXPECT_GT(a.wall_ms, 0.0);
  }
}

TEST(Compare, ReferenceAgainstItselfIsExact) {
  // The rope scene says 20 iterations: the compared newton gets the same budget and tolerance.
  const CompareResult r = run_compare(small_rope({"newton"}, {20}));
  const Model model = build_model(r.scene);
  IncrementalPotential G(model);
  ASSERT_EQ(r.rows.size(), 3u);
  for (const auto& row : r.rows) {
    ASSERT_TRUE(row.rel_error && row.grad_norm && row.G);
    EXPECT_LT(*row.rel_error, 1e-9) << "frame " << row.frame;
    const State& start = r.reference_states.at(std::size_t(row.frame - 1));
    G.set_step(start, r.scene.dt);
    const double g0 = G.gradient_norm(start.position);
    EXPECT_LE(*row.grad_norm, 1e-8 * g0) << "frame " << row.frame;
    const auto& ref = r.reference_frames.at(std::size_t(row.frame - 1));
    ASSERT_TRUE(ref.relative_gradient.has_value());
    EXPECT_LE(*ref.relative_gradient, r.scene.solver.tolerance);
  }
  EXPECT_TRUE(r.warnings.empty()) << r.warnings.front();
}

// The reference against mathematics, not against itself (TEST-AUDIT item 8): one mass hanging
// from a pinned end on one spring, along gravity, so the implicit Euler step is one linear
// equation in the height s: m/h^2 (s - y) - (a - l - s)/alpha = 0, y = s_n + h v_n - h^2 g, a
// the anchor's height. Each reference frame from the reference's own start. The bound: G's
// Hessian is at least M/h^2 (the spring is in tension, its curvature across the line is >= 0),
// so |x - x*| <= |grad G| h^2/m, with |grad G| the reference's stopping gradient, plus round-off.
TEST(Compare, ReferenceIsTheClosedFormImplicitEulerStep) {
  CompareOptions o;
  o.scene = "rope";
  o.overrides = {"objects.0.segments=1", "objects.0.start=[0,2,0]", "objects.0.end=[0,1.5,0]"};
  o.solvers = {"xpbd"};
  o.iterations = {5};
  o.frames = 3;
  const CompareResult r = run_compare(o);
  const Model model = build_model(r.scene);
  ASSERT_EQ(model.particle_count(), 2u);
  ASSERT_EQ(model.distance.size(), 1u);
  ASSERT_EQ(model.inverse_mass[0], 0);
  const Real h = r.scene.dt, m = model.mass[1], alpha = model.distance.compliance[0];
  const Real l = model.distance.rest_length[0], a = model.rest_position[0].y(), g = -model.gravity.y();
  ASSERT_GT(alpha, 0);
  IncrementalPotential G(model);
  ASSERT_EQ(r.reference_states.size(), 4u);
  for (int f = 1; f <= 3; ++f) {
    const State& start = r.reference_states[std::size_t(f - 1)];
    const State& end = r.reference_states[std::size_t(f)];
    const Real sn = start.position[1].y(), y = sn + h * start.velocity[1].y() - h * h * g;
    const Real s = (m * y / (h * h) + (a - l) / alpha) / (m / (h * h) + 1 / alpha);
    ASSERT_LT(s, a - l);  // in tension, as the bound assumes
    G.set_step(start, h);
    const auto& ref = r.reference_frames.at(std::size_t(f - 1));
    ASSERT_TRUE(ref.relative_gradient.has_value());
    const Real bound = *ref.relative_gradient * G.gradient_norm(start.position) * h * h / m +
                       64 * std::numeric_limits<Real>::epsilon() * a;
    EXPECT_NEAR(end.position[1].y(), s, bound) << "frame " << f;
    EXPECT_NEAR(end.position[1].x(), 0, bound) << "frame " << f;
    EXPECT_NEAR(end.velocity[1].y(), (s - sn) / h, 2 * bound / h) << "frame " << f;
    EXPECT_GT(std::abs(s - sn), 1e3 * bound) << "frame " << f << ": the mass moves, the check is not 0 = 0";
  }
}

TEST(Compare, ReferenceMinimisesG) {
  // Every registered solver that takes the scene, at small and large budgets: none gets below
  // the reference's G of the same frame (x* minimises G).
  const CompareResult r = run_compare(small_rope({"all"}, {1, 5, 50}));
  ASSERT_GE(r.solvers.size(), 3u);  // pbd, xpbd, newton at least
  std::size_t checked = 0;
  for (const auto& row : r.rows) {
    if (!row.G) continue;
    const auto& ref = r.reference_frames.at(std::size_t(row.frame - 1));
    ASSERT_TRUE(ref.G.has_value());
    EXPECT_LE(*ref.G, *row.G + 1e-12 * std::abs(*ref.G)) << row.solver << " k=" << row.iterations << " frame " << row.frame;
    ++checked;
  }
  EXPECT_GE(checked, 3 * 3 * 3u);
}

TEST(Compare, SummaryAndThresholds) {
  const CompareResult r = run_compare(small_rope({"xpbd", "newton"}, {200, 5}));
  EXPECT_EQ(r.iterations, (std::vector<int>{5, 200}));  // sorted
  const auto summary = compare_summary(r);
  ASSERT_EQ(summary.size(), 4u);
  for (const auto& s : summary) {
    EXPECT_EQ(s.failed_frames, 0);
    ASSERT_TRUE(s.median_rel_error && s.median_wall_ms);
  }
  const auto reach = compare_thresholds(summary, {1e-2, 1e-12});
  ASSERT_EQ(reach.size(), 4u);
  EXPECT_EQ(reach[2].solver, "newton");
  ASSERT_TRUE(reach[2].iterations.has_value());
  const std::string csv = compare_csv(r);
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "solver,iterations,frame,wall_ms,rel_error,grad_norm,G,max_violation");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 2 * 2 * 3);
  EXPECT_EQ(csv.find("nan"), std::string::npos);
  const std::string gp = compare_gnuplot_script(r);
  EXPECT_NE(gp.find("error_vs_iterations.png"), std::string::npos);
  EXPECT_NE(gp.find("error_vs_time.png"), std::string::npos);
  EXPECT_NE(gp.find("'xpbd'"), std::string::npos);
}

TEST(Compare, AllAndExclusions) {
  const CompareResult r = run_compare(small_rope({"all", "-newton"}, {2}));
  EXPECT_EQ(std::count(r.solvers.begin(), r.solvers.end(), "newton"), 0);
  EXPECT_EQ(std::count(r.solvers.begin(), r.solvers.end(), "xpbd"), 1);
  const CompareResult q = run_compare(small_rope({"-pbd"}, {2}));
  EXPECT_EQ(std::count(q.solvers.begin(), q.solvers.end(), "pbd"), 0);
  EXPECT_EQ(std::count(q.solvers.begin(), q.solvers.end(), "newton"), 1);
}

// Runs `options` expecting an InputError whose `where` and message contain the given texts.
void expect_input_error(const CompareOptions& options, const std::string& where, const std::string& text) {
  try {
    run_compare(options);
    ADD_FAILURE() << "no InputError (expected " << where << ": ..." << text << "...)";
  } catch (const InputError& e) {
    EXPECT_NE(e.where().find(where), std::string::npos) << e.what();
    EXPECT_NE(e.message().find(text), std::string::npos) << e.what();
  }
}

TEST(Compare, Validation) {
  expect_input_error(small_rope({"xpbd", "nope"}, {5}), "--solvers", "available: pbd, xpbd");
  expect_input_error(small_rope({"xpbd"}, {5, 0}), "--iterations", "positive");
  auto o = small_rope({"xpbd"}, {5});
  o.frames = 0;
  expect_input_error(o, "--frames", ">= 1");
  o = small_rope({"xpbd"}, {5});
  o.reference = "nope";
  expect_input_error(o, "--reference", "available");
  o = small_rope({"xpbd"}, {5});
  o.overrides.push_back("solver.substeps=3");
  expect_input_error(o, "solver.substeps", "substeps 1");
  // A reference that cannot take the scene (newton: tethers are inequality constraints, which
  // its SQP has no place for): the message says why.
  o = small_rope({"xpbd"}, {5});
  o.overrides.push_back("objects.0.tethers=true");
  expect_input_error(o, "--reference newton", "tether");
}

// A hard (inextensible) rope: Newton's SQP step is the reference; it satisfies C to round-off,
// and fast projection and PBD at many iterations land on the same manifold close to it.
TEST(Compare, HardRopeAgainstSqpNewton) {
  auto o = small_rope({"fast-projection", "pbd"}, {1, 50});
  o.overrides.push_back(R"(objects.0.material={"density": 0.1})");  // no young: inextensible
  const CompareResult r = run_compare(o);
  for (const auto& f : r.reference_frames) EXPECT_LT(f.max_violation, 1e-10) << "frame " << f.frame;
  for (int f = 1; f <= 3; ++f) {
    const CompareRow& fp = row_of(r, "fast-projection", 50, f);
    ASSERT_TRUE(fp.rel_error && fp.max_violation);
    EXPECT_LT(*fp.max_violation, 1e-10) << "frame " << f;
    // Fast projection projects onto C = 0 rather than minimising G on it, so it differs from
    // the SQP step by a method error, not round-off: 0.05 is a measured regression value
    // (2026-12-17: 2.0e-4, 3.8e-3, 1.65e-2 on frames 1-3, the error growing with the speed).
    EXPECT_LT(*fp.rel_error, 0.05) << "frame " << f;
    EXPECT_LE(*fp.max_violation, *row_of(r, "fast-projection", 1, f).max_violation) << "frame " << f;
  }
}

}  // namespace
}  // namespace taut

namespace taut {
namespace {

// A contact scene (the drape cloth, 11 x 11 with its centre vertex on the sphere, 0.5 mm in
// the barrier from frame 0): newton is the reference with the barrier, every solver that takes
// colliders is measured against it, and G is reported (the barrier is part of it). The
// tolerances are measured regression values (2e-8 and 7e-9 measured at 200 iterations).
TEST(Compare, ContactSceneAgainstNewtonWithTheBarrier) {
  CompareOptions o;
  o.scene = "drape";
  o.overrides = {"dt=0.01", "objects.0.center=[0,0.9105,0]", "objects.0.resolution=[11,11]",
                 R"(objects.0.bending="none")"};
  o.iterations = {200};
  o.frames = 3;
  const CompareResult r = run_compare(o);
  EXPECT_TRUE(r.energy) << r.energy_reason;
  for (const char* s : {"pbd", "xpbd", "newton", "projective", "quasi-newton", "vbd", "stable-constrained"})
    EXPECT_NE(std::find(r.solvers.begin(), r.solvers.end(), s), r.solvers.end()) << s;
  EXPECT_EQ(std::find(r.solvers.begin(), r.solvers.end(), "fast-projection"), r.solvers.end());
  for (const auto& f : r.reference_frames) {
    EXPECT_GT(f.step_norm, 0) << "frame " << f.frame;  // the contact moved the step off y
    ASSERT_TRUE(f.relative_gradient);
    EXPECT_LE(*f.relative_gradient, 1e-9) << "frame " << f.frame;
  }
  for (int f = 1; f <= 3; ++f) {
    ASSERT_TRUE(row_of(r, "newton", 200, f).rel_error);
    EXPECT_EQ(*row_of(r, "newton", 200, f).rel_error, 0) << f;
    for (const char* s : {"quasi-newton", "vbd", "stable-constrained"}) {
      const CompareRow& row = row_of(r, s, 200, f);
      ASSERT_TRUE(row.rel_error) << s;
      EXPECT_LT(*row.rel_error, 1e-6) << s << " frame " << f;
      EXPECT_EQ(row.max_violation, 0.0) << s;
    }
  }
}

}  // namespace
}  // namespace taut
