// No allocation inside a step (issue: hot loops allocate nothing). Its own executable, because it
// replaces the global operator new and C's malloc family with counting ones.
#include <taut/taut.hpp>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>

namespace {
std::atomic<long> allocations{0};
}

// C's allocator too (TEST-AUDIT item 10): Eigen's aligned_malloc and other C code call malloc,
// not operator new. glibc's own entry points do the work; under AddressSanitizer, which
// replaces malloc itself, only operator new is counted.
#if defined(__has_feature)
#if __has_feature(address_sanitizer)  // clang's spelling of GCC's __SANITIZE_ADDRESS__
#define TAUT_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define TAUT_ASAN 1
#endif
#if defined(__GLIBC__) && !defined(TAUT_ASAN)
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void* malloc(std::size_t n) {
  ++allocations;
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) {
  ++allocations;
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) {
  ++allocations;
  return __libc_realloc(p, n);
}
void* memalign(std::size_t alignment, std::size_t n) {
  ++allocations;
  return __libc_memalign(alignment, n);
}
void* aligned_alloc(std::size_t alignment, std::size_t n) { return memalign(alignment, n); }
int posix_memalign(void** p, std::size_t alignment, std::size_t n) {
  *p = memalign(alignment, n);
  return *p ? 0 : 12;  // ENOMEM
}
}
constexpr bool counts_malloc = true;
#else
constexpr bool counts_malloc = false;
#endif

void* operator new(std::size_t n) {
  if (!counts_malloc) ++allocations;  // else counted in malloc
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
// Every other form too, so each pair allocates and frees through the same functions: with only
// the plain ones replaced, AddressSanitizer's own nothrow and array forms (std::stable_sort's
// temporary buffer) met the free() above and failed as alloc-dealloc-mismatch
// (`make test-sanitize`, docs/reliability.md). Without ASan the C++ runtime's forms call these.
void* operator new[](std::size_t n) { return ::operator new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  if (!counts_malloc) ++allocations;
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept { return ::operator new(n, t); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }

int main() {
  int failures = 0;
  {  // The counters see what they must, or every check below would pass for nothing.
    const long before = allocations.load();
    void* volatile block = std::malloc(24);
    std::free(block);
    int* volatile object = new int(1);
    delete object;
    const long seen = allocations.load() - before;
    if (seen != (counts_malloc ? 2 : 1)) {
      std::printf("FAIL: the counting allocators saw %ld of %d allocations\n", seen, counts_malloc ? 2 : 1);
      return 1;
    }
  }
  // drape: springs, bending, a collider; membrane_cloth: membranes; beam: corotated tetrahedra;
  // sphere_sweep: moving sphere and capsule colliders; torus_drape: a mesh collider. Contact
  // between bodies (cloth_fold, trampoline) below: its lists grow with the contact, so it is
  // checked once the contact is established.
  for (const char* base : {"drape", "membrane_cloth", "beam", "sphere_sweep", "torus_drape"})
  for (const char* scheme : {"gauss-seidel", "colored-gauss-seidel", "colored-symmetric-gauss-seidel", "jacobi"})
    for (const char* solver : {"pbd", "xpbd", "xpbd+primal_correction"})
      for (const char* chebyshev : {"false", "0.9"}) {
        const std::string name = base;
        const bool primal = std::string(solver) == "xpbd+primal_correction";
        std::vector<std::string> set = {std::string("solver.scheme=\"") + scheme + "\"",
                                        std::string("solver.name=\"") + (primal ? "xpbd" : solver) + "\"",
                                        std::string("solver.chebyshev=") + chebyshev};
        if (primal) set.push_back("solver.primal_correction=true");
        if (name != "beam") set.push_back("objects.0.resolution=[64,64]");
        // The cube starts on the cloth: contact pairs from the first (warm-up) step on.
        // (corotated: pbd refuses neo-Hookean.)
        if (name == "trampoline") {
          set.push_back("objects.1.center=[0,0.655,0]");
          set.push_back("objects.1.material.model=\"corotated\"");
        }
        taut::SceneDesc scene = taut::load_scene(name, set);
        const taut::Model model = taut::build_model(scene);
        auto s = taut::make_solver(scene.solver, model);
        taut::State state = taut::initial_state(model);
        taut::StepOptions options;
        options.dt = scene.dt;
        options.iterations = 5;
        options.threads = 2;
        taut::StepReport report = s->step(model, state, options);  // warm-up: thread pool, lazy tables
        s->residuals(model, state, report);
        const long before = allocations.load();
        for (int k = 0; k < 3; ++k) {
          report = s->step(model, state, options);
          s->residuals(model, state, report);
        }
        const long during = allocations.load() - before;
        if (during != 0) {
          std::printf("FAIL: %s %s %s chebyshev=%s: %ld allocations in 3 steps\n", base, solver, scheme, chebyshev, during);
          ++failures;
        }
      }
  // Contact between bodies (src/collision/body_contact.cpp): the candidate and contact lists,
  // the grid and the detection's bound are reused; a steady contact allocates nothing. The fold
  // is checked after it has landed and folded (frame 60 of 120), on the serial and a coloured
  // scheme. (trampoline is not: its cube still bounces off the cloth around frame 40.)
  for (const char* base : {"cloth_fold"})
    for (const char* scheme : {"gauss-seidel", "colored-gauss-seidel"})
      for (const char* solver : {"xpbd"}) {
        const std::string name = base;
        std::vector<std::string> set = {std::string("solver.scheme=\"") + scheme + "\"",
                                        std::string("solver.name=\"") + solver + "\""};
        const taut::SceneDesc scene = taut::load_scene(name, set);
        const taut::Model model = taut::build_model(scene);
        auto s = taut::make_solver(scene.solver, model);
        taut::State state = taut::initial_state(model);
        const taut::StepOptions options = taut::step_options(scene, 2);
        const int warm = 60;
        taut::StepReport report;
        for (int k = 0; k < warm; ++k) report = taut::step_frame(*s, model, state, options);
        s->residuals(model, state, report);
        const long before = allocations.load();
        std::size_t pairs = ~std::size_t(0);  // the fewest contact pairs of the 3 steps
        for (int k = 0; k < 3; ++k) {
          report = taut::step_frame(*s, model, state, options);
          s->residuals(model, state, report);
          pairs = std::min(pairs, report.vertex_triangle_contacts + report.edge_edge_contacts);
        }
        const long during = allocations.load() - before;
        if (during != 0 || pairs == 0) {
          std::printf("FAIL: %s %s %s: %ld allocations in 3 steps, %zu contact pairs\n", base, solver, scheme, during,
                      pairs);
          ++failures;
        }
      }
  // Adaptive substeps (solver.max_substeps) with a keyed collider: the count and the sweep come
  // from the state and the motion's keys, nothing stored.
  {
    const taut::SceneDesc scene =
        taut::load_scene("sphere_sweep", {"solver.max_substeps=32", "solver.substep_motion=0.002"});
    const taut::Model model = taut::build_model(scene);
    auto s = taut::make_solver(scene.solver, model);
    taut::State state = taut::initial_state(model);
    const taut::StepOptions options = taut::step_options(scene, 2);
    for (int k = 0; k < 30; ++k) taut::step_frame(*s, model, state, options);
    const long before = allocations.load();
    int most = 0;
    for (int k = 0; k < 3; ++k) most = std::max(most, taut::step_frame(*s, model, state, options).substeps);
    const long during = allocations.load() - before;
    if (during != 0 || most <= scene.solver.substeps) {
      std::printf("FAIL: sphere_sweep, adaptive substeps: %ld allocations in 3 steps, at most %d substeps\n", during, most);
      ++failures;
    }
  }
  // A deforming mesh collider (two cube files): blended and refitted in place every substep.
  {
    const std::string dir = "/tmp/taut_no_allocation_anim";
    std::system(("mkdir -p " + dir).c_str());
    for (int k = 0; k < 2; ++k) {
      FILE* f = std::fopen((dir + "/cube_" + std::to_string(k) + ".obj").c_str(), "w");
      const double h = 0.3 + 0.1 * k;
      for (int v = 0; v < 8; ++v) std::fprintf(f, "v %g %g %g\n", (v & 1) ? h : -h, (v & 2) ? h : -h, (v & 4) ? h : -h);
      std::fprintf(f, "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 2 4 8 6\nf 1 5 7 3\n");
      std::fclose(f);
    }
    const taut::SceneDesc scene = taut::parse_scene(R"({"name": "d", "dt": 0.01,
      "objects": [{"type": "cloth", "size": [1, 1], "resolution": [64, 64], "center": [0, 0.35, 0], "normal": [0, 1, 0]}],
      "colliders": [{"type": "mesh", "sequence": "cube_%d.obj", "fps": 10, "friction": 0.3}]})", "d.json", dir);
    const taut::Model model = taut::build_model(scene);
    auto s = taut::make_solver(scene.solver, model);
    taut::State state = taut::initial_state(model);
    taut::StepOptions options;
    options.dt = scene.dt;
    options.threads = 2;
    taut::StepReport report = s->step(model, state, options);
    const long before = allocations.load();
    for (int k = 0; k < 3; ++k) report = s->step(model, state, options);
    const long during = allocations.load() - before;
    if (during != 0 || report.contacts == 0) {
      std::printf("FAIL: deforming mesh: %ld allocations in 3 steps, %zu contacts\n", during, report.contacts);
      ++failures;
    }
  }
  // vbd: colours on two threads, with and without the line search and Chebyshev.
  for (const char* line_search : {"true", "false"})
    for (const char* chebyshev : {"false", "0.9"}) {
      taut::SceneDesc scene = taut::load_scene(
          "hanging_cloth", {"objects.0.resolution=[64,64]", "solver.name=\"vbd\"",
                            std::string("solver.line_search=") + line_search, std::string("solver.chebyshev=") + chebyshev});
      const taut::Model model = taut::build_model(scene);
      auto s = taut::make_solver(scene.solver, model);
      taut::State state = taut::initial_state(model);
      taut::StepOptions options;
      options.dt = scene.dt;
      options.iterations = 5;
      options.threads = 2;
      taut::StepReport report = s->step(model, state, options);
      s->residuals(model, state, report);
      const long before = allocations.load();
      for (int k = 0; k < 3; ++k) {
        report = s->step(model, state, options);
        s->residuals(model, state, report);
      }
      const long during = allocations.load() - before;
      if (during != 0) {
        std::printf("FAIL: vbd line_search=%s chebyshev=%s: %ld allocations in 3 steps\n", line_search, chebyshev, during);
        ++failures;
      }
    }
  // projective and quasi-newton: the prefactored matrix, the local step's slots and the
  // L-BFGS history are sized in prepare (corotated tetrahedra; a cloth with isometric bending).
  for (const char* solver : {"projective", "quasi-newton"})
    for (const char* base : {"beam", "hanging_cloth"}) {
      std::vector<std::string> set = {std::string("solver.name=\"") + solver + "\""};
      if (std::string(base) == "hanging_cloth") set.push_back("objects.0.bending=\"isometric\"");
      const taut::SceneDesc scene = taut::load_scene(base, set);
      const taut::Model model = taut::build_model(scene);
      auto s = taut::make_solver(scene.solver, model);
      taut::State state = taut::initial_state(model);
      taut::StepOptions options;
      options.dt = scene.dt;
      options.iterations = 5;
      options.threads = 2;
      taut::StepReport report = s->step(model, state, options);
      s->residuals(model, state, report);
      const long before = allocations.load();
      for (int k = 0; k < 3; ++k) {
        report = s->step(model, state, options);
        s->residuals(model, state, report);
      }
      const long during = allocations.load() - before;
      if (during != 0) {
        std::printf("FAIL: %s %s: %ld allocations in 3 steps\n", solver, base, during);
        ++failures;
      }
    }
  if (failures == 0) std::printf("no allocation in any step%s\n", counts_malloc ? " (operator new and malloc counted)" : "");
  return failures == 0 ? 0 : 1;
}
