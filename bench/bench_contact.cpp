// Google Benchmark: contact between bodies on a 100 x 100 cloth (scene cloth_fold at resolution
// [100, 100]: a cloth dropped edge first onto the ground, folding onto itself). One frame (10
// substeps x 5 XPBD iterations) with self-contact against the same cloth without the `contact`
// block, both timed from the same folded state (40 frames with contact first), in one run; the
// counters give the collide stage's share (broad phase and candidate filter), the rest of the
// step is the solve (constraints, collider contacts and the pair projections).
#include <taut/taut.hpp>

#include <benchmark/benchmark.h>

#include <memory>

namespace {

constexpr int warm_frames = 40;

const taut::SceneDesc& fold_scene() {
  static const taut::SceneDesc scene = taut::load_scene("cloth_fold", {"objects.0.resolution=[100,100]"});
  return scene;
}

// The folded start both variants share: warm_frames frames with contact, made once.
const taut::State& folded_state() {
  static const taut::State state = [] {
    const taut::Model model = taut::build_model(fold_scene());
    auto solver = taut::make_solver(fold_scene().solver, model);
    taut::State s = taut::initial_state(model);
    const taut::StepOptions options = taut::step_options(fold_scene(), 1);
    for (int f = 0; f < warm_frames; ++f) taut::step_frame(*solver, model, s, options);
    return s;
  }();
  return state;
}

void BM_ClothFoldFrame(benchmark::State& st, bool contact) {
  taut::SceneDesc scene = fold_scene();
  if (!contact) scene.contact.reset();
  const taut::Model model = taut::build_model(scene);
  auto solver = taut::make_solver(scene.solver, model);
  taut::State state = folded_state();
  const taut::StepOptions options = taut::step_options(scene, int(st.range(0)));
  double collide_ms = 0, pairs = 0, colliders = 0;
  for (auto _ : st) {
    const taut::StepReport r = taut::step_frame(*solver, model, state, options);
    collide_ms += r.collide_ms;
    pairs += double(r.vertex_triangle_contacts + r.edge_edge_contacts);
    colliders += double(r.contacts);
  }
  const double n = double(st.iterations());
  st.counters["collide_ms"] = collide_ms / n;
  st.counters["pairs"] = pairs / n;
  st.counters["collider_contacts"] = colliders / n;
  st.counters["particles"] = double(model.particle_count());
}

}  // namespace

// A fixed number of frames, so both variants step through the same stretch of the fold.
BENCHMARK_CAPTURE(BM_ClothFoldFrame, with_self_contact, true)->Arg(1)->Iterations(10)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ClothFoldFrame, without_contact, false)->Arg(1)->Iterations(10)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
