// A rope held at one end, stepped with XPBD through taut::core alone: the smallest program that
// uses taut as a library. It checks what it prints (exit 1 otherwise), so it doubles as the
// install test's payload (tests/install/test_install.sh).
#include <taut/model.hpp>
#include <taut/scene.hpp>
#include <taut/solver.hpp>
#include <taut/state.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>

int main() {
  const taut::SceneDesc scene = taut::parse_scene(R"({
    "name": "consumer_rope", "dt": 0.016666666666666666, "frames": 120,
    "solver": {"name": "xpbd", "iterations": 20, "substeps": 4},
    "objects": [{"name": "rope", "type": "rope", "start": [0, 1, 0], "end": [1, 1, 0], "segments": 20,
                 "material": {"density": 0.1, "young": 1e7, "radius": 0.005}, "pin": {"indices": [0]}}]})",
                                                  "consumer.json", "");
  const taut::Model model = taut::build_model(scene);
  auto solver = taut::make_solver(scene.solver, model);
  taut::State state = taut::initial_state(model);
  const taut::StepOptions options{scene.dt, scene.solver.substeps, scene.solver.iterations, 1};
  double lowest_tip = 1, highest = -1;
  for (int f = 1; f <= scene.frames; ++f) {
    if (solver->step(model, state, options).status != taut::StepStatus::ok) {
      std::fprintf(stderr, "frame %d: non-finite state\n", f);
      return 1;
    }
    lowest_tip = std::min(lowest_tip, state.position.back().y());
    for (const taut::Vec3& x : state.position) highest = std::max(highest, x.y());
  }
  // Released level, the rope swings down (its tip passes far below the pin) and, undamped,
  // never rises above where it started (energy); each segment stays near its rest 0.05 m.
  double longest = 0;
  for (std::size_t i = 1; i < state.position.size(); ++i)
    longest = std::max(longest, (state.position[i] - state.position[i - 1]).norm());
  std::printf("lowest tip height %.4f m, highest point %.4f m, longest segment %.5f m\n", lowest_tip, highest, longest);
  const bool pinned = state.position.front() == model.rest_position.front();
  const bool fell = lowest_tip < 0.5;
  const bool held = std::abs(longest - 0.05) < 0.005 && highest < 1.001;
  return pinned && fell && held ? 0 : 1;
}
