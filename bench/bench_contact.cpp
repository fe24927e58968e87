// Google Benchmark: contact between bodies on a 100 x 100 cloth (scene cloth_fold at resolution
// [100, 100]: a cloth dropped edge first onto the ground, folding onto itself). One frame (10
// substeps x 5 XPBD iterations) with self-contact against the same cloth without the `contact`
// block, both timed from the same folded state (40 frames with contact first), in one run; the
// issue's case, a 100 x 100 cloth draping a 3072-triangle torus (scene torus_drape) with and
// without self-contact; a 50 x 50 cloth on a 35 000-triangle body mesh, with and without; and
// four 100 x 100 cloths (40 000 particles) dropped flat onto each other and the ground, with self-
// and object contact (timed from frame 12, when all four lie in a stack), against the same frames
// without the `contact` block from the same stacked state. Each variant steps one frame
// untimed before its timed frames (run_frames: a run's one-off work, in first_frame_ms). The counters split the
// step into its stages, per frame: broad_ms (the detections and repairs of the pair list),
// narrow_ms (the rest of the collide stage: the list's filter by the substep's motion, and the
// collider contacts), solve_ms (the rest of the step), of which projection_ms projects the pairs;
// detections, repairs and extensions (a list carried into the next step) per frame; pairs (the
// last substep's).
#include <taut/taut.hpp>

#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numbers>
#include <string>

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

void count(benchmark::State& st, const taut::Model& model, double frames, double collide_ms, double broad_ms,
           double projection_ms, double detections, double repairs, double extensions, double pairs,
           double colliders) {
  const double n = frames;
  st.counters["collide_ms"] = collide_ms / n;
  st.counters["broad_ms"] = broad_ms / n;
  st.counters["narrow_ms"] = (collide_ms - broad_ms) / n;
  st.counters["projection_ms"] = projection_ms / n;
  st.counters["detections"] = detections / n;
  st.counters["repairs"] = repairs / n;
  st.counters["extensions"] = extensions / n;
  st.counters["pairs"] = pairs / n;
  st.counters["collider_contacts"] = colliders / n;
  st.counters["particles"] = double(model.particle_count());
}

// Steps frames of scene from state, timing each; the counters as above (solve_ms from the
// frame's own wall time less its collide stage). One frame is stepped first, untimed, with the
// same solver: a run's first frame holds its one-off work (the surface's rest neighbourhood,
// once per model; the first detection into empty buffers), which the first_frame_ms counter
// reports apart, so the timed frames are the steady state both variants run in.
void run_frames(benchmark::State& st, const taut::SceneDesc& scene, const taut::Model& model, taut::State state) {
  auto solver = taut::make_solver(scene.solver, model);
  const taut::StepOptions options = taut::step_options(scene, int(st.range(0)));
  const auto w0 = std::chrono::steady_clock::now();
  taut::step_frame(*solver, model, state, options);
  const double first_frame_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - w0).count();
  double collide_ms = 0, broad_ms = 0, projection_ms = 0, detections = 0, repairs = 0, extensions = 0, pairs = 0,
         colliders = 0, step_ms = 0;
  for (auto _ : st) {
    const auto t0 = std::chrono::steady_clock::now();
    const taut::StepReport r = taut::step_frame(*solver, model, state, options);
    step_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    collide_ms += r.collide_ms;
    broad_ms += r.broad_phase_ms;
    projection_ms += r.pair_projection_ms;
    detections += double(r.body_detections);
    repairs += double(r.body_repairs);
    extensions += double(r.body_extensions);
    pairs += double(r.vertex_triangle_contacts + r.edge_edge_contacts);
    colliders += double(r.contacts);
  }
  const double n = double(st.iterations());
  count(st, model, n, collide_ms, broad_ms, projection_ms, detections, repairs, extensions, pairs, colliders);
  st.counters["solve_ms"] = (step_ms - collide_ms) / n;
  st.counters["first_frame_ms"] = first_frame_ms;
}

void BM_ClothFoldFrame(benchmark::State& st, bool contact) {
  taut::SceneDesc scene = fold_scene();
  if (!contact) scene.contact.reset();
  const taut::Model model = taut::build_model(scene);
  run_frames(st, scene, model, folded_state());
}

// Four 100 x 100 cloths, 1 m square, flat, 2 cm apart above the ground (the lowest at 5 cm),
// self- and object contact of thickness 4 mm; 12 frames (0.2 s) before timing, by when the
// stack has landed.
const taut::SceneDesc& stack_scene() {
  static const taut::SceneDesc scene = [] {
    std::string objects;
    for (int k = 0; k < 4; ++k) {
      objects += std::string(k ? ", " : "") + R"({"name": "cloth)" + std::to_string(k) +
                 R"(", "type": "cloth", "size": [1, 1], "resolution": [100, 100], "normal": [0, 1, 0], "center": [)" +
                 std::to_string(0.03 * k) + ", " + std::to_string(0.05 + 0.02 * k) +
                 R"(, 0], "material": {"density": 0.2, "young": 1e5, "poisson": 0.3, "thickness": 0.001}})";
    }
    return taut::parse_scene(R"({"name": "cloth_stack", "dt": 0.016666666666666666, "gravity": [0, -9.81, 0],
      "damping": 0.1, "solver": {"name": "xpbd", "scheme": "gauss-seidel", "iterations": 5, "substeps": 10},
      "objects": [)" + objects + R"(],
      "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "friction": 0.6, "margin": 0.003}],
      "contact": {"self": true, "objects": true, "thickness": 0.004, "friction": 0.3}})",
                             "cloth_stack.json", ".");
  }();
  return scene;
}

void BM_ClothStackFrame(benchmark::State& st, bool contact) {
  taut::SceneDesc scene = stack_scene();
  if (!contact) scene.contact.reset();
  static const taut::Model stacked = taut::build_model(stack_scene());
  static const taut::State landed = [] {
    auto solver = taut::make_solver(stack_scene().solver, stacked);
    taut::State s = taut::initial_state(stacked);
    const taut::StepOptions options = taut::step_options(stack_scene(), 1);
    for (int f = 0; f < 12; ++f) taut::step_frame(*solver, stacked, s, options);
    return s;
  }();
  const taut::Model model = taut::build_model(scene);
  run_frames(st, scene, model, landed);
}

// A closed torus (major radius R, tube radius r, nu x nv quads split in two: 2 nu nv triangles,
// oriented outward as scripts/make_torus.py writes them) as an OBJ in the temporary directory,
// for a mesh collider; returns its path.
std::string torus_obj(double R, double r, int nu, int nv) {
  const auto path = std::filesystem::temp_directory_path() /
                    ("taut_bench_torus_" + std::to_string(2 * nu * nv) + ".obj");
  std::ofstream f(path);
  f.precision(9);
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const double u = 2 * std::numbers::pi * i / nu, v = 2 * std::numbers::pi * j / nv;
      f << "v " << (R + r * std::cos(v)) * std::cos(u) << ' ' << r * std::sin(v) << ' '
        << (R + r * std::cos(v)) * std::sin(u) << '\n';
    }
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const int a = i * nv + j + 1, b = ((i + 1) % nu) * nv + j + 1, c = ((i + 1) % nu) * nv + (j + 1) % nv + 1,
                d = i * nv + (j + 1) % nv + 1;
      f << "f " << a << ' ' << d << ' ' << c << "\nf " << a << ' ' << c << ' ' << b << '\n';
    }
  return path.string();
}

// The issue's case: scene torus_drape with its cloth at 100 x 100 (1.2 m square, 12 mm spacing)
// falling onto a torus of 64 x 24 x 2 = 3072 triangles (the shipped torus.obj's R = 0.3 m,
// r = 0.12 m, finer), self-contact of thickness 4 mm (the `contact` default) and friction 0.3.
// Timed from frame 25 (0.4 s and one untimed frame; the cloth reaches the torus at about frame 14
// and drapes over it).
constexpr int drape_warm_frames = 24;

const taut::SceneDesc& drape_scene() {
  static const taut::SceneDesc scene = [] {
    taut::SceneDesc s = taut::load_scene("torus_drape", {"objects.0.resolution=[100,100]"});
    s.colliders.at(0).file = torus_obj(0.3, 0.12, 64, 24);
    s.contact = taut::ContactDesc{};
    s.contact->friction = 0.3;
    return s;
  }();
  return scene;
}

const taut::State& draped_state() {
  static const taut::State state = [] {
    const taut::Model model = taut::build_model(drape_scene());
    auto solver = taut::make_solver(drape_scene().solver, model);
    taut::State s = taut::initial_state(model);
    const taut::StepOptions options = taut::step_options(drape_scene(), 1);
    for (int f = 0; f < drape_warm_frames; ++f) taut::step_frame(*solver, model, s, options);
    return s;
  }();
  return state;
}

void BM_TorusDrapeFrame(benchmark::State& st, bool contact) {
  taut::SceneDesc scene = drape_scene();
  if (!contact) scene.contact.reset();
  const taut::Model model = taut::build_model(scene);
  run_frames(st, scene, model, draped_state());
}

// The same cloth's fall, frames 2-11 from the start (it meets the torus at about frame 14).
void BM_TorusDrapeFall(benchmark::State& st, bool contact) {
  taut::SceneDesc scene = drape_scene();
  if (!contact) scene.contact.reset();
  const taut::Model model = taut::build_model(scene);
  run_frames(st, scene, model, taut::initial_state(model));
}

// A 50 x 50 cloth (1 m square) dropped onto a body mesh of 35 000 triangles (a closed torus,
// R = 0.3 m, r = 0.15 m, 175 x 100 x 2 triangles, about 8 mm edges) as a mesh collider, with
// self-contact (4 mm); timed from frame 21, when it lies on the body.
const taut::SceneDesc& body_scene() {
  static const taut::SceneDesc scene = [] {
    const std::string body = torus_obj(0.3, 0.15, 175, 100);
    return taut::parse_scene(R"({"name": "cloth_on_body", "dt": 0.016666666666666666,
      "gravity": [0, -9.81, 0], "damping": 0.1,
      "solver": {"name": "xpbd", "scheme": "colored-gauss-seidel", "iterations": 10, "substeps": 4},
      "objects": [{"name": "cloth", "type": "cloth", "size": [1, 1], "resolution": [50, 50],
        "center": [0, 0.45, 0], "normal": [0, 1, 0],
        "material": {"density": 0.2, "young": 1e6, "poisson": 0.3, "thickness": 0.001}}],
      "colliders": [{"type": "mesh", "file": ")" + body + R"(", "translate": [0, 0.15, 0], "friction": 0.3, "margin": 0.005},
        {"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "friction": 0.5, "margin": 0.005}],
      "contact": {"self": true, "objects": true, "thickness": 0.004, "friction": 0.3}})",
                             "cloth_on_body.json", ".");
  }();
  return scene;
}

void BM_ClothOnBodyFrame(benchmark::State& st, bool contact) {
  taut::SceneDesc scene = body_scene();
  if (!contact) scene.contact.reset();
  static const taut::State landed = [] {
    const taut::Model model = taut::build_model(body_scene());
    auto solver = taut::make_solver(body_scene().solver, model);
    taut::State s = taut::initial_state(model);
    const taut::StepOptions options = taut::step_options(body_scene(), 1);
    for (int f = 0; f < 20; ++f) taut::step_frame(*solver, model, s, options);
    return s;
  }();
  const taut::Model model = taut::build_model(scene);
  run_frames(st, scene, model, landed);
}

}  // namespace

// A fixed number of frames, so both variants step through the same stretch of the fold. The
// argument is the thread count (the torus cases on 1 and 2: wall time per frame).
BENCHMARK_CAPTURE(BM_ClothFoldFrame, with_self_contact, true)->Arg(1)->Iterations(10)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ClothFoldFrame, without_contact, false)->Arg(1)->Iterations(10)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_TorusDrapeFrame, with_self_contact, true)->Arg(1)->Arg(2)->Iterations(10)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_TorusDrapeFrame, without_contact, false)->Arg(1)->Arg(2)->Iterations(10)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_TorusDrapeFall, with_self_contact, true)->Arg(1)->Arg(2)->Iterations(10)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_TorusDrapeFall, without_contact, false)->Arg(1)->Arg(2)->Iterations(10)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ClothOnBodyFrame, with_self_contact, true)->Arg(1)->Iterations(10)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ClothOnBodyFrame, without_contact, false)->Arg(1)->Iterations(10)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ClothStackFrame, with_contact, true)->Arg(1)->Iterations(5)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ClothStackFrame, without_contact, false)->Arg(1)->Iterations(5)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
