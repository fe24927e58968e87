#pragma once
// Small helpers shared by the tests: scenes inline as JSON, runs without output.
#include <taut/taut.hpp>

#include <string>
#include <vector>

namespace taut::test {

inline SceneDesc scene_from_json(const std::string& json, const std::vector<std::string>& overrides = {}) {
  return parse_scene(json, "test.json", "", overrides);
}

/// Runs a scene in memory; returns the final state. `each` sees every frame's state.
template <class F>
State simulate(const SceneDesc& scene, F&& each) {
  const Model model = build_model(scene, &tetrahedralize);
  auto solver = make_solver(scene.solver, model);
  State state = initial_state(model);
  const StepOptions options = step_options(scene);
  for (int f = 1; f <= scene.frames; ++f) {
    solver->step(model, state, options);
    state.frame = f;
    each(model, state);
  }
  return state;
}

inline State simulate(const SceneDesc& scene) {
  return simulate(scene, [](const Model&, const State&) {});
}

/// Static equilibrium by one Newton step of the scene's dt: with dt = 1000 s the inertia term
/// M/h^2 is negligible against the elastic stiffness, so argmin G is the elastic equilibrium.
inline State static_solve(const SceneDesc& scene) {
  const Model model = build_model(scene);
  auto solver = make_solver(scene.solver, model);
  State state = initial_state(model);
  StepOptions options;
  options.dt = scene.dt;
  options.iterations = scene.solver.iterations;
  solver->step(model, state, options);
  return state;
}

}  // namespace taut::test
