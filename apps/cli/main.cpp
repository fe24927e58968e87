// The `taut` command line (INTERFACE.md). Subcommands only parse and dispatch.
#include <taut/compare.hpp>
#include <taut/taut.hpp>

#include <CLI/CLI.hpp>

#include "sweep_launch.hpp"

#ifdef TAUT_HAS_BULLET
#include "bullet_peer.hpp"
#endif
#ifdef TAUT_HAS_VIEWER
#include "viewer.hpp"
#endif

#include <charconv>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>

#include <unistd.h>

namespace {

int error_exit(const std::string& where, const std::string& what, int code) {
  std::cerr << "taut: error: " << (where.empty() ? "" : where + ": ") << what << "\n";
  return code;
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

struct RunArgs {
  std::string scene;
  std::optional<int> frames, substeps, max_substeps, iterations, threads;
  std::optional<double> dt;
  std::optional<std::string> solver, scheme, out, stats;
  std::optional<int> checkpoint_every;
  std::optional<std::string> resume;  // the --out DIR of the run to continue
  std::string format = "obj";
  std::vector<std::string> sets;
  bool quiet = false;
  bool check_intersections = false;
  bool render = false;  // --render and its picture options (as taut render)
  int width = 640, height = 480;
  std::string video = "none";
  std::optional<double> fps;
};

// The options `taut render` and `taut run --render` share; checked before anything is written.
taut::RenderDirOptions render_options(int width, int height, const std::string& video, std::optional<double> fps,
                                      int threads) {
  taut::RenderDirOptions o;
  o.width = width;
  o.height = height;
  o.video = taut::parse_video_kind(video);
  o.fps = fps;
  o.threads = threads;
  return o;
}

void print_render_result(const taut::RenderDirResult& r) {
  std::printf("taut: render: %zu frames of %dx%d in %.2f s (%.1f ms/frame, of which PNG %.1f) -> %s .. %s\n",
              r.pngs.size(), r.camera.width, r.camera.height, r.render_s, 1000 * r.render_s / double(r.pngs.size()),
              1000 * r.png_s / double(r.pngs.size()), r.pngs.front().c_str(), r.pngs.back().c_str());
  for (const auto& v : r.videos) std::printf("taut: render: video -> %s\n", v.c_str());
  if (!r.videos.empty()) std::printf("taut: render: ffmpeg took %.2f s\n", r.video_s);
}

// Through a temporary and a rename: a stats or bench file is never seen half-written, not even
// when a signal stops taut run.
void write_text_file(const std::string& path, const std::string& text) {
  const auto parent = std::filesystem::path(path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent);
  taut::write_file_atomically(path, text);
}

// SIGINT / SIGTERM during taut run: the handler only records the signal (async-signal-safe);
// the run loop reads it between frames (RunOptions::stop), finishes, and taut exits 128 + signal.
// SA_RESETHAND: a second signal takes its default action at once, for a frame that takes too long.
// A signal the parent set to be ignored (a shell's background job ignores SIGINT) stays ignored.
volatile std::sig_atomic_t stop_signal = 0;

void record_stop_signal(int sig) { stop_signal = sig; }

class StopHandlers {
 public:
  StopHandlers() {
    for (int k = 0; k < 2; ++k) {
      sigaction(signals_[k], nullptr, &old_[k]);
      if (old_[k].sa_handler == SIG_IGN) continue;
      struct sigaction sa {};
      sigemptyset(&sa.sa_mask);
      sa.sa_handler = record_stop_signal;
      sa.sa_flags = SA_RESETHAND | SA_RESTART;
      sigaction(signals_[k], &sa, nullptr);
    }
  }
  ~StopHandlers() {
    for (int k = 0; k < 2; ++k) sigaction(signals_[k], &old_[k], nullptr);
  }
  StopHandlers(const StopHandlers&) = delete;
  StopHandlers& operator=(const StopHandlers&) = delete;

 private:
  const int signals_[2] = {SIGINT, SIGTERM};
  struct sigaction old_[2] {};
};

// Fails now, before simulating, if `path` can never be written as a file (INTERFACE.md:
// bad input writes nothing).
void check_output_file(const std::string& option, const std::string& path) {
  namespace fs = std::filesystem;
  if (fs::is_directory(path)) throw taut::InputError(option + " " + path, "is a directory, not a file");
  for (fs::path p = fs::absolute(path).parent_path(); !p.empty(); p = p.parent_path()) {
    if (fs::exists(p)) {
      if (!fs::is_directory(p)) throw taut::InputError(option + " " + path, "'" + p.string() + "' is not a directory");
      return;
    }
    if (p == p.root_path()) return;
  }
}

// Command-line options are overrides like --set, so they are validated like the file.
std::vector<std::string> run_overrides(const RunArgs& a) {
  std::vector<std::string> overrides;
  if (a.frames) overrides.push_back("frames=" + std::to_string(*a.frames));
  if (a.dt) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "dt=%.17g", *a.dt);
    overrides.push_back(buf);
  }
  if (a.substeps) overrides.push_back("solver.substeps=" + std::to_string(*a.substeps));
  if (a.max_substeps) overrides.push_back("solver.max_substeps=" + std::to_string(*a.max_substeps));
  if (a.iterations) overrides.push_back("solver.iterations=" + std::to_string(*a.iterations));
  if (a.solver) overrides.push_back("solver.name=\"" + *a.solver + "\"");
  if (a.scheme) overrides.push_back("solver.scheme=\"" + *a.scheme + "\"");
  for (const auto& s : a.sets) overrides.push_back(s);
  return overrides;
}

int cmd_run(const RunArgs& a) {
  if (a.threads && *a.threads < 0) throw taut::InputError("--threads", "must be >= 0 (0: all cores)");
  std::optional<taut::RenderDirOptions> render;
  if (a.render) {
    render = render_options(a.width, a.height, a.video, a.fps, a.threads.value_or(0));
    taut::check_render_options(*render);  // as taut render does, before simulating
  }
  if (a.stats) check_output_file("--stats", *a.stats);
  if (a.out && std::filesystem::exists(*a.out) && !std::filesystem::is_directory(*a.out))
    throw taut::InputError("--out " + *a.out, "exists and is not a directory");
  if (a.checkpoint_every && *a.checkpoint_every < 1)
    throw taut::InputError("--checkpoint-every", "must be >= 1 (frames between checkpoints)");
  if (a.resume) {
    namespace fs = std::filesystem;
    if (a.out && fs::weakly_canonical(*a.out) != fs::weakly_canonical(*a.resume))
      throw taut::InputError("--out " + *a.out, "differs from --resume " + *a.resume +
                                                    " (a resumed run writes on in the directory it continues)");
    if (a.render)
      throw taut::InputError("--render", "cannot be combined with --resume (the earlier frames are not in memory): "
                                         "render the finished run with taut render " + *a.resume);
  }
  taut::SceneDesc scene = taut::load_scene(a.scene, run_overrides(a));
  taut::RunOptions options;
  options.check_intersections = a.check_intersections;
  options.out_dir = a.resume ? *a.resume : a.out ? *a.out : "out/" + scene.name;
  options.checkpoint_every = a.checkpoint_every.value_or(0);
  options.resume = a.resume.has_value();
  options.stop = &stop_signal;
  options.formats = split_list(a.format);
  if (options.formats.empty()) options.formats = {"obj"};
  options.threads = a.threads.value_or(0);

  using clock = std::chrono::steady_clock;
  const auto start = clock::now();
  auto last_print = start;
  bool printed = false;
  // --render: through render.json's text, exactly as `taut render DIR` reads it, so the pictures
  // are the same. With a scene camera and a plane collider each frame is drawn as it is made;
  // otherwise the frames are kept, because the camera or the ground needs the whole sequence.
  taut::RenderSetup render_setup;
  std::vector<taut::RenderMesh> render_frames;
  std::unique_ptr<taut::SequenceRenderer> streaming;
  const taut::Model* render_model = nullptr;
  if (render) {
    render_setup = taut::parse_render_setup(taut::render_setup_json(taut::render_setup(scene)),
                                            options.out_dir + "/render.json");
    options.on_start = [&](const taut::Model& model) {
      render_model = &model;
      if (!taut::needs_all_frames(render_setup))
        streaming = std::make_unique<taut::SequenceRenderer>(render_setup, taut::Bounds{}, options.out_dir, *render);
    };
  }
  options.on_frame = [&](const taut::State& state, const taut::FrameDiagnostics&) {
    if (streaming) streaming->add(taut::render_mesh(*render_model, state));
    else if (render) render_frames.push_back(taut::render_mesh(*render_model, state));
    if (a.quiet) return;
    const auto now = clock::now();
    if (now - start < std::chrono::seconds(1) || now - last_print < std::chrono::milliseconds(200)) return;
    last_print = now;
    printed = true;
    std::fprintf(stderr, "\rtaut: %s: frame %d/%d", scene.name.c_str(), state.frame, scene.frames);
    std::fflush(stderr);
  };

  taut::RunInfo info;
  int code = 0;
  {
    const StopHandlers handlers;  // until the run returns; then (stats, pictures) a signal acts at once
    try {
      taut::run_simulation(scene, options, info);
    } catch (const taut::SimulationError& e) {
      if (printed) std::fputc('\n', stderr);
      printed = false;
      code = error_exit(scene.source, e.what(), 1);
    }
  }
  const int frames_done = int(info.frames.size());
  if (printed) std::fprintf(stderr, "\rtaut: %s: frame %d/%d\n", scene.name.c_str(), frames_done, scene.frames);
  if (code == 0 && stop_signal != 0) {
    info.signal = stop_signal;
    code = 128 + stop_signal;  // the shell's convention: 130 for SIGINT, 143 for SIGTERM
  }
  if (a.stats) write_text_file(*a.stats, taut::stats_json(info));
  if (info.signal != 0) {
    std::fprintf(stderr, "taut: %s: stopped by %s after frame %d of %d%s\n", scene.name.c_str(),
                 info.signal == SIGINT ? "SIGINT" : "SIGTERM", frames_done, scene.frames,
                 options.checkpoint_every > 0
                     ? ("; continue with taut run " + a.scene + " --resume " + options.out_dir).c_str()
                     : "");
    return code;
  }
  if (code == 0 && !a.quiet) {
    // With adaptive substeps, the range the frames took and the frames that wanted more.
    std::string substeps;
    if (info.options.max_substeps > info.options.substeps && !info.frames.empty()) {
      int fewest = info.frames.front().substeps, most = fewest, limited = 0;
      for (const auto& f : info.frames) {
        fewest = std::min(fewest, f.substeps);
        most = std::max(most, f.substeps);
        limited += (f.warnings & taut::warning_substep_limit) != 0;
      }
      substeps = ", " + std::to_string(fewest) + "-" + std::to_string(most) + " substeps a frame";
      if (limited > 0) substeps += " (" + std::to_string(limited) + " frames at max_substeps)";
    }
    std::printf("taut: %s: %d frames, %zu particles%s, %.3f s simulating -> %s/\n", scene.name.c_str(),
                scene.frames, info.particles, substeps.c_str(), info.simulate_wall_s, options.out_dir.c_str());
  }
  if (code == 0 && render) {
    const taut::RenderDirResult r = streaming ? streaming->finish()
                                              : taut::render_frames(render_setup, render_frames, options.out_dir, *render);
    if (!a.quiet) print_render_result(r);
  }
  return code;
}

struct BenchArgs {
  std::optional<std::string> json;
  std::optional<int> threads;
  std::string cases;  // comma list of case-name prefixes, empty: all
  bool quick = false;
  std::optional<std::string> peer;  // "bullet": time Bullet's soft body on the same cloth
};

// bench_cloth N from a case's overrides ("objects.0.resolution=[N,N]"), 0 if not a cloth case.
int bench_cloth_size(const taut::BenchCase& c) {
  if (c.scene != "bench_cloth") return 0;
  for (const auto& o : c.overrides)
    if (o.rfind("objects.0.resolution=[", 0) == 0) return std::atoi(o.c_str() + 22);
  return 100;
}

int cmd_bench(const BenchArgs& a) {
  if (a.threads && *a.threads < 0) throw taut::InputError("--threads", "must be >= 0 (0: all cores)");
  if (a.json) {
    check_output_file("--json", *a.json);
    // One file, no directories made: a mistyped path fails now, not after the whole suite.
    const auto dir = std::filesystem::absolute(*a.json).parent_path();
    if (!std::filesystem::is_directory(dir))
      throw taut::InputError("--json " + *a.json, "directory '" + dir.string() + "' does not exist");
  }
  if (a.peer) {
    if (*a.peer != "bullet") throw taut::InputError("--peer", "unknown peer '" + *a.peer + "' (expected bullet)");
#ifndef TAUT_HAS_BULLET
    throw taut::InputError("--peer", "this taut was built without Bullet: install libbullet-dev "
                                     "(scripts/install-deps.sh does) and rebuild");
#endif
  }
  std::vector<taut::BenchCase> suite = taut::default_bench_suite();
  if (!a.cases.empty()) {
    const auto wanted = split_list(a.cases);
    std::vector<taut::BenchCase> chosen;
    for (const auto& c : suite)
      for (const auto& w : wanted)
        if (c.name.rfind(w, 0) == 0) { chosen.push_back(c); break; }
    if (chosen.empty()) throw taut::InputError("--cases", "no benchmark case starts with '" + a.cases + "'");
    suite = chosen;
  }
  if (a.quick)
    for (auto& c : suite) { c.frames = std::min(c.frames, 8); c.warmup = std::min(c.warmup, 2); }
  std::printf("%-22s %9s %6s %4s %10s %10s %12s %11s\n", "case", "particles", "iters", "thr", "ms/step",
              "(min-max)", "proj/s", "edge strain");
  std::vector<taut::BenchResult> results;
  for (const auto& c : suite) {
    taut::BenchResult r = taut::run_bench_case(c, a.threads.value_or(0));
    std::printf("%-22s %9zu %6d %4d %10.3f %4.2f-%-5.2f %12.4g %11.3e\n", c.name.c_str(), r.particles, r.iterations,
                r.threads, r.ms_per_step, r.ms_per_step_min, r.ms_per_step_max, r.projections_per_s, r.mean_edge_strain);
    std::fflush(stdout);
#ifdef TAUT_HAS_BULLET
    // Bullet's generateBendingConstraints builds a dense (particles x particles) int table: 40 MB
    // at N = 64, 400 MB at N = 100, and past 2^31 entries (a crash) at N = 256; so N <= 100.
    if (const int n = bench_cloth_size(c); a.peer && n > 0 && n <= 100) {
      const taut_cli::PeerResult p = taut_cli::run_bullet_cloth(n, c.frames, c.warmup);
      taut::PeerTiming t;
      t.engine = std::string("bullet ") + TAUT_BULLET_VERSION + " soft body (float)";
      t.particles = p.particles;
      t.constraints = p.links;
      t.iterations = 5;
      t.ms_per_step = p.ms_per_step;
      t.ms_per_step_min = p.ms_per_step_min;
      t.ms_per_step_max = p.ms_per_step_max;
      t.mean_edge_strain = p.mean_edge_strain;
      const double links_per_s = p.ms_per_step > 0 ? double(p.links) * 5 / (p.ms_per_step / 1000) : 0;
      std::printf("%-22s %9zu %6d %4d %10.3f %4.2f-%-5.2f %12.4g %11.3e  (bullet/taut %.2fx)\n", "  peer: bullet",
                  p.particles, 5, 1, p.ms_per_step, p.ms_per_step_min, p.ms_per_step_max, links_per_s,
                  p.mean_edge_strain, r.ms_per_step > 0 ? p.ms_per_step / r.ms_per_step : 0.0);
      std::fflush(stdout);
      r.peer = t;
    }
#endif
    results.push_back(r);
  }
  const taut::MachineBounds bounds = taut::measure_machine_bounds();
  std::printf("memory bandwidth (STREAM triad): %.1f GB/s -> XPBD distance bound %.3g proj/s (88 B each)\n",
              bounds.triad_gb_per_s, bounds.bandwidth_bound_per_s());
  std::printf("arithmetic peak (one core, FMA): %.1f GFLOP/s -> XPBD distance bound %.3g proj/s (33 flops each)\n",
              bounds.peak_gflops, bounds.arithmetic_bound_per_s());
  if (a.json) {
    std::string machine;
    if (std::ifstream cpu("/proc/cpuinfo"); cpu)
      for (std::string line; std::getline(cpu, line);)
        if (line.rfind("model name", 0) == 0) { machine = line.substr(line.find(':') + 2); break; }
    write_text_file(*a.json, taut::bench_json(results, bounds, machine));
  }
  return 0;
}

struct TetmeshArgs {
  std::string in, out;
  std::optional<double> max_edge;
  bool keep_surface = false;
};

// `taut tetmesh IN OUT [--max-edge H]`: a closed OBJ surface tetrahedralised (or a .msh/.node
// mesh converted), written as Gmsh 4.1 (.msh) or TetGen (.node + .ele) (docs/meshes.md).
int cmd_tetmesh(const TetmeshArgs& a) {
  namespace fs = std::filesystem;
  auto ext_of = [](const std::string& p) {
    std::string e = fs::path(p).extension().string();
    for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return e;
  };
  const std::string out_ext = ext_of(a.out);
  if (out_ext != ".msh" && out_ext != ".node")
    throw taut::InputError(a.out, "the output must end in .msh (Gmsh 4.1) or .node (TetGen .node + .ele)");
  if (a.max_edge && !(*a.max_edge > 0 && std::isfinite(*a.max_edge)))
    throw taut::InputError("--max-edge", "must be a positive length");
  check_output_file("output", a.out);
  taut::TetMesh mesh;
  if (ext_of(a.in) == ".obj") {
    const taut::TriangleMesh surface = taut::read_obj(a.in);
    double max_edge = 0;
    if (a.max_edge) {
      max_edge = *a.max_edge;
    } else {  // default: a tenth of the bounding-box diagonal
      taut::Vec3 lo = surface.vertices.at(0), hi = lo;
      for (const auto& x : surface.vertices) { lo = lo.cwiseMin(x); hi = hi.cwiseMax(x); }
      max_edge = (hi - lo).norm() / 10;
    }
    mesh = taut::tetrahedralize(surface, max_edge, a.in, a.keep_surface);
  } else {
    if (a.max_edge) throw taut::InputError("--max-edge", "applies only to an .obj surface (a tetrahedral mesh is converted as it is)");
    if (a.keep_surface) throw taut::InputError("--keep-surface", "applies only to an .obj surface (a tetrahedral mesh is converted as it is)");
    mesh = taut::read_tet_mesh(a.in);
  }
  const auto parent = fs::path(a.out).parent_path();
  if (!parent.empty()) fs::create_directories(parent);
  if (out_ext == ".msh") taut::write_gmsh(a.out, mesh);
  else taut::write_tetgen(a.out, mesh);
  std::printf("taut: tetmesh: %zu tetrahedra, %zu vertices -> %s%s\n", mesh.tets.size(), mesh.vertices.size(),
              a.out.c_str(), out_ext == ".node" ? (" + " + fs::path(a.out).replace_extension(".ele").string()).c_str() : "");
  return 0;
}

struct CompareArgs {
  std::string scene;
  std::string solvers = "all";
  std::string reference = "newton";
  int frames = 10;
  std::string iterations = "1,2,5,10,20,50,100";
  std::optional<std::string> out;
  std::optional<int> threads;
  std::vector<std::string> sets;
  bool quiet = false;
};

// "5,20,200" -> {5, 20, 200}: every item a positive integer, nothing else.
std::vector<int> parse_iterations(const std::string& list) {
  std::vector<int> out;
  for (const auto& item : split_list(list)) {
    int k = 0;
    const auto [end, ec] = std::from_chars(item.data(), item.data() + item.size(), k);
    if (ec != std::errc() || end != item.data() + item.size() || k < 1)
      throw taut::InputError("--iterations", "'" + item + "' is not a positive integer (give a comma list like 5,20,200)");
    out.push_back(k);
  }
  if (out.empty()) throw taut::InputError("--iterations", "give at least one iteration count (a comma list like 5,20,200)");
  return out;
}

// `taut compare SCENE`: every solver against the reference, step by step (docs/solvers.md).
int cmd_compare(const CompareArgs& a) {
  if (a.out && std::filesystem::exists(*a.out) && !std::filesystem::is_directory(*a.out))
    throw taut::InputError("--out " + *a.out, "exists and is not a directory");
  taut::CompareOptions options;
  options.scene = a.scene;
  options.overrides = a.sets;
  options.solvers = split_list(a.solvers);
  if (options.solvers.empty()) throw taut::InputError("--solvers", "give at least one solver name (or all)");
  options.reference = a.reference;
  options.frames = a.frames;
  options.iterations = parse_iterations(a.iterations);
  options.threads = a.threads.value_or(0);
  bool progress_shown = false;
  if (!a.quiet && isatty(fileno(stderr)))  // a progress line rewritten in place: terminals only
    options.progress = [&](const std::string& what) {
      std::fprintf(stderr, "\r\033[Ktaut: compare: %s", what.c_str());
      std::fflush(stderr);
      progress_shown = true;
    };
  const taut::CompareResult result = taut::run_compare(options);
  if (progress_shown) std::fprintf(stderr, "\r\033[K");
  const std::string dir = a.out ? *a.out : "out/" + result.scene.name + "/compare";
  const std::string plot_warning = taut::write_compare(result, dir);
  for (const auto& w : result.warnings) std::fprintf(stderr, "taut: warning: compare: %s\n", w.c_str());
  if (!plot_warning.empty()) std::fprintf(stderr, "taut: warning: compare: %s\n", plot_warning.c_str());
  if (a.quiet) return 0;
  for (const auto& n : result.notes) std::printf("taut: compare: note: %s\n", n.c_str());
  std::printf("taut: compare: %s: %d frame(s) of dt %.6g s, reference %s (at most %d iterations, tolerance %.3g)\n",
              result.scene.name.c_str(), result.scene.frames, result.scene.dt, result.reference.c_str(),
              result.scene.solver.iterations, result.scene.solver.tolerance);
  const auto summary = taut::compare_summary(result);
  std::printf("%-20s %6s %12s %14s %14s\n", "solver", "iters", "median ms", "rel_error", "|grad G|");
  for (const auto& s : summary) {
    auto num = [](const std::optional<double>& v, const char* fmt) {
      char buf[32];
      if (!v) return std::string("-");
      std::snprintf(buf, sizeof buf, fmt, *v);
      return std::string(buf);
    };
    std::printf("%-20s %6d %12s %14s %14s%s\n", s.solver.c_str(), s.iterations, num(s.median_wall_ms, "%.4g").c_str(),
                num(s.median_rel_error, "%.3e").c_str(), num(s.median_grad_norm, "%.3e").c_str(),
                s.failed_frames ? (" (" + std::to_string(s.failed_frames) + " frame(s) failed)").c_str() : "");
  }
  std::printf("fewest iterations to a median relative error of 1%% / 0.01%%:\n");
  const auto reach = taut::compare_thresholds(summary, {1e-2, 1e-4});
  for (std::size_t i = 0; i + 1 < reach.size(); i += 2) {
    auto cell = [&](const taut::CompareThreshold& t) {
      char buf[64];
      if (!t.iterations) std::snprintf(buf, sizeof buf, "not within %d", result.iterations.back());
      else std::snprintf(buf, sizeof buf, "%d (%.4g ms)", *t.iterations, t.wall_ms.value_or(0));
      return std::string(buf);
    };
    std::printf("  %-20s %-24s %s\n", reach[i].solver.c_str(), cell(reach[i]).c_str(), cell(reach[i + 1]).c_str());
  }
  std::printf("taut: compare: -> %s/ (compare.csv, summary.csv, reference.csv, plots.gp%s)\n", dir.c_str(),
              plot_warning.empty() ? ", error_vs_iterations.png, error_vs_time.png" : "");
  return 0;
}

struct RenderArgs {
  std::string dir;
  int width = 640, height = 480;
  std::string video = "none";
  std::optional<double> fps;
  std::optional<int> threads;
  bool quiet = false;
};

// `taut render DIR`: the frames of a finished run as PNG pictures, optionally a video
// (docs/rendering.md).
int cmd_render(const RenderArgs& a) {
  taut::RenderDirOptions options = render_options(a.width, a.height, a.video, a.fps, a.threads.value_or(0));
  bool progress_shown = false;
  if (!a.quiet && isatty(fileno(stderr)))
    options.progress = [&](int done, int total) {
      std::fprintf(stderr, "\r\033[Ktaut: render: frame %d/%d", done, total);
      std::fflush(stderr);
      progress_shown = true;
    };
  const taut::RenderDirResult r = taut::render_directory(a.dir, options);
  if (progress_shown) std::fprintf(stderr, "\r\033[K");
  if (!a.quiet) print_render_result(r);
  return 0;
}

struct ViewArgs {
  RunArgs run;  // the scene and its run options (--frames: play N frames, then exit)
  int width = 960, height = 540;
  std::optional<std::string> screenshot, record;
  std::vector<double> drag;  // PARTICLE X Y Z
};

// `taut view SCENE`: the simulation live in a window (docs/viewer.md).
int cmd_view(const ViewArgs& a) {
#ifdef TAUT_HAS_VIEWER
  if (a.run.threads && *a.run.threads < 0) throw taut::InputError("--threads", "must be >= 0 (0: all cores)");
  if (a.screenshot) check_output_file("--screenshot", *a.screenshot);
  taut_view::ViewerOptions o;
  RunArgs scene_args = a.run;
  scene_args.frames.reset();  // the viewer plays on; --frames N stops it after N frames
  o.scene = taut::load_scene(a.run.scene, run_overrides(scene_args));
  o.threads = a.run.threads.value_or(0);
  o.width = a.width;
  o.height = a.height;
  o.frames = a.run.frames;
  o.screenshot = a.screenshot;
  o.record = a.record;
  if (!a.drag.empty()) {
    if (a.drag.size() != 4 || a.drag[0] < 0 || a.drag[0] != std::floor(a.drag[0]))
      throw taut::InputError("--drag", "give PARTICLE X Y Z (a particle index and a target point in metres)");
    o.drag = taut_view::ViewerOptions::Drag{taut::Index(a.drag[0]), taut::Vec3(a.drag[1], a.drag[2], a.drag[3])};
  }
  try {
    return taut_view::run_viewer(o);
  } catch (const taut_view::NoDisplay& e) {
    return error_exit("view", std::string(e.what()) + "; use taut run SCENE --render (or taut render DIR) for pictures", 2);
  }
#else
  (void)a;
  return error_exit("view", "this taut was built without the viewer: install libglfw3-dev, libgl-dev and libimgui-dev "
                            "(scripts/install-deps.sh does) and rebuild; taut run SCENE --render makes pictures", 2);
#endif
}

int cmd_scenes() {
  for (const auto& s : taut::list_builtin_scenes()) std::printf("%-16s %s\n", s.name.c_str(), s.description.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"taut: position-based and implicit-Euler simulation of deformable bodies", "taut"};
  app.set_version_flag("--version", std::string("taut ") + taut::version());
  app.require_subcommand(1);

  RunArgs run;
  std::string solver_help = "solver:";
  for (const auto& s : taut::solver_list()) solver_help += " " + s.name;
  std::string format_help = "comma list of frame formats (default obj; available:";
  for (const auto& f : taut::frame_formats()) format_help += " " + f;
  format_help += "; see docs/formats.md)";
  std::string scheme_help = "iteration scheme:";
  for (const auto& s : taut::scheme_list()) scheme_help += " " + s;
  CLI::App* run_cmd = app.add_subcommand("run", "simulate a scene (a .json file or a built-in scene name)");
  run_cmd->footer("Exit status: 0 done; 1 the simulation failed (NaN/Inf), frames before it written; 2 bad usage or "
                  "input, nothing written; 130 (SIGINT) or 143 (SIGTERM): stopped after the frame in progress, with "
                  "its frames, --stats and (with --checkpoint-every) a checkpoint written.");
  run_cmd->add_option("scene", run.scene, "scene file or built-in scene name")->required();
  run_cmd->add_option("--frames", run.frames, "frames to simulate (frame 0 is the initial state)");
  run_cmd->add_option("--dt", run.dt, "frame time step in seconds");
  run_cmd->add_option("--substeps", run.substeps, "substeps per frame");
  run_cmd->add_option("--max-substeps", run.max_substeps,
                      "adaptive substeps: up to this many per frame, none moving a particle farther than "
                      "solver.substep_motion (docs/scene-format.md#adaptive-substeps)");
  run_cmd->add_option("--iterations", run.iterations, "solver iterations per substep");
  run_cmd->add_option("--solver", run.solver, solver_help);
  run_cmd->add_option("--scheme", run.scheme, scheme_help);
  run_cmd->add_option("--threads", run.threads, "worker threads (default: all cores)");
  run_cmd->add_option("--out", run.out, "write frames here (default: out/<scene name>/)");
  run_cmd->add_option("--format", run.format, format_help);
  run_cmd->add_option("--stats", run.stats, "write the statistics JSON here");
  run_cmd->add_option("--set", run.sets, "override a scene field: PATH=VALUE (repeatable)");
  run_cmd->add_option("--checkpoint-every", run.checkpoint_every,
                      "write DIR/checkpoint.taut every K frames, after the last frame and when stopped by SIGINT/SIGTERM "
                      "(docs/reliability.md)");
  run_cmd->add_option("--resume", run.resume,
                      "continue the run in DIR from DIR/checkpoint.taut, bit for bit; give the same scene and options "
                      "(only --frames may differ)")
      ->check(CLI::ExistingDirectory);
  run_cmd->add_flag("--quiet", run.quiet, "no progress output");
  run_cmd->add_flag("--check-intersections", run.check_intersections,
                    "count each frame's crossing pairs of surface triangles (an exact-sign segment-triangle test) "
                    "into the stats' crossing_triangles");
  const std::string video_help = "also encode DIR/<scene>.mp4 (H.264) and/or .gif with ffmpeg: mp4, gif, both or none (default)";
  CLI::Option* render_flag = run_cmd->add_flag("--render", run.render,
                                               "also render every frame to DIR/render/frame_NNNN.png, as taut render DIR does");
  run_cmd->add_option("--width", run.width, "with --render: picture width in pixels (default 640)")->needs(render_flag);
  run_cmd->add_option("--height", run.height, "with --render: picture height in pixels (default 480)")->needs(render_flag);
  run_cmd->add_option("--video", run.video, "with --render: " + video_help)->needs(render_flag);
  run_cmd->add_option("--fps", run.fps, "with --render: video frame rate (default 1/dt)")->needs(render_flag);
  CLI::App* scenes_cmd = app.add_subcommand("scenes", "list the built-in scenes");
  RenderArgs render;
  CLI::App* render_cmd = app.add_subcommand(
      "render", "render the frames of a taut run output directory to PNG (DIR/render/), optionally a video (docs/rendering.md)");
  render_cmd->add_option("dir", render.dir, "the --out directory of a taut run (frame_NNNN.obj, render.json)")->required();
  render_cmd->add_option("--width", render.width, "picture width in pixels (default 640)");
  render_cmd->add_option("--height", render.height, "picture height in pixels (default 480)");
  render_cmd->add_option("--video", render.video, video_help);
  render_cmd->add_option("--fps", render.fps, "video frame rate (default 1/dt of the run, else 30)");
  render_cmd->add_option("--threads", render.threads, "worker threads (default: all cores); the pictures do not depend on it");
  render_cmd->add_flag("--quiet", render.quiet, "no progress or summary output");
  TetmeshArgs tetmesh;
  CLI::App* tetmesh_cmd = app.add_subcommand("tetmesh", "tetrahedralise a closed OBJ surface (or convert a .msh/.node mesh)");
  tetmesh_cmd->add_option("IN", tetmesh.in, "closed triangle surface (.obj) or tetrahedral mesh (.msh, .node, .ele)")->required();
  tetmesh_cmd->add_option("OUT", tetmesh.out, "output mesh: .msh (Gmsh ASCII 4.1) or .node (TetGen .node + .ele)")->required();
  tetmesh_cmd->add_option("--max-edge", tetmesh.max_edge, "target tetrahedron edge length (default: bounding-box diagonal / 10)");
  tetmesh_cmd->add_flag("--keep-surface", tetmesh.keep_surface,
                        "keep the surface's own triangles as the boundary (not remeshed; the interior is graded from their sizes)");
  CompareArgs compare;
  CLI::App* compare_cmd = app.add_subcommand(
      "compare", "measure solvers against a reference (newton) step by step: CSV and log-log plots (docs/solvers.md)");
  compare_cmd->add_option("scene", compare.scene, "scene file or built-in scene name")->required();
  std::string solvers_help = "comma list of solvers to compare; all (default): those that accept the scene; -NAME leaves one out of all; available:";
  for (const auto& s : taut::solver_list()) solvers_help += " " + s.name;
  compare_cmd->add_option("--solvers", compare.solvers, solvers_help);
  compare_cmd->add_option("--reference", compare.reference,
                          "ground-truth solver (default newton; its iterations and tolerance come from the scene: "
                          "--set solver.iterations=..., --set solver.tolerance=...)");
  compare_cmd->add_option("--frames", compare.frames, "frames measured (default 10): each one step from the reference's state");
  compare_cmd->add_option("--iterations", compare.iterations, "comma list of iteration budgets (default 1,2,5,10,20,50,100)");
  compare_cmd->add_option("--out", compare.out, "write compare.csv, the plots and more here (default: out/<scene name>/compare/)");
  compare_cmd->add_option("--threads", compare.threads, "worker threads (default: all cores)");
  compare_cmd->add_option("--set", compare.sets, "override a scene field: PATH=VALUE (repeatable)");
  compare_cmd->add_flag("--quiet", compare.quiet, "no progress output and no table (warnings still go to stderr)");
  ViewArgs view;
  CLI::App* view_cmd = app.add_subcommand("view", "watch a scene simulate live in a window, drag it, tune it (docs/viewer.md)");
  view_cmd->add_option("scene", view.run.scene, "scene file or built-in scene name")->required();
  view_cmd->add_option("--frames", view.run.frames, "play this many frames, then exit (with --screenshot: headless tests)");
  view_cmd->add_option("--dt", view.run.dt, "frame time step in seconds");
  view_cmd->add_option("--substeps", view.run.substeps, "substeps per frame (also in the panel)");
  view_cmd->add_option("--max-substeps", view.run.max_substeps, "adaptive substeps: up to this many per frame");
  view_cmd->add_option("--iterations", view.run.iterations, "solver iterations per substep (also in the panel)");
  view_cmd->add_option("--solver", view.run.solver, solver_help);
  view_cmd->add_option("--scheme", view.run.scheme, scheme_help);
  view_cmd->add_option("--threads", view.run.threads, "worker threads (default: all cores)");
  view_cmd->add_option("--set", view.run.sets, "override a scene field: PATH=VALUE (repeatable)");
  view_cmd->add_option("--width", view.width, "window width in pixels (default 960)");
  view_cmd->add_option("--height", view.height, "window height in pixels (default 540)");
  view_cmd->add_option("--screenshot", view.screenshot, "with --frames: write the window's picture here (PNG) at the end");
  view_cmd->add_option("--record", view.record, "record the frames that play to DIR (frame_NNNN.obj + render.json, for taut render DIR)");
  view_cmd->add_option("--drag", view.drag, "scripted mouse drag: hold particle PARTICLE at X Y Z from frame 0 (prints where it ends)")
      ->expected(4);
  BenchArgs bench;
  CLI::App* bench_cmd = app.add_subcommand("bench", "run the fixed benchmark suite and print a table");
  bench_cmd->add_option("--json", bench.json, "also write the results as JSON here");
  bench_cmd->add_option("--threads", bench.threads, "worker threads (default: all cores)");
  bench_cmd->add_option("--cases", bench.cases, "comma list of case-name prefixes (e.g. 'bench_cloth N=100,rope')");
  bench_cmd->add_flag("--quick", bench.quick, "few steps per case (a smoke test, not a measurement)");
  bench_cmd->add_option("--peer", bench.peer,
                        "also time another engine on the same cloth in the same run: bullet (bench_cloth N <= 100)");
  taut_cli::SweepArgs sweep;
  CLI::App* sweep_cmd = app.add_subcommand(
      "sweep", "run a scene for every combination of parameter values on Dask: DIR/sweep.csv, DIR/runs/<id>/ (docs/python.md)");
  sweep_cmd->add_option("scene", sweep.scene, "scene file or built-in scene name")->required();
  sweep_cmd->add_option("--param", sweep.params,
                        "PATH=V1,V2,...: a scene field (the dotted path of --set) and its values; commas inside [] or {} "
                        "belong to a value (repeatable)")->required();
  sweep_cmd->add_flag("--zip", sweep.zip, "the i-th values of every --param together, not every combination");
  sweep_cmd->add_option("--frames", sweep.frames, "frames of each run (default: the scene's)");
  sweep_cmd->add_option("--scheduler", sweep.scheduler,
                        "the address of a running dask scheduler (tcp://HOST:8786); default: a local cluster");
  sweep_cmd->add_option("--workers", sweep.workers, "worker processes of the local cluster (default: all cores)");
  sweep_cmd->add_option("--threads", sweep.threads, "threads of each run (default 1: runs in parallel, not threads)");
  sweep_cmd->add_option("--format", sweep.format, "also write each run's frames in these formats to DIR/runs/<id>/");
  sweep_cmd->add_option("--retries", sweep.retries, "times a task that raised is tried again (default 2)");
  sweep_cmd->add_option("--out", sweep.out, "the sweep's folder (sweep.csv, runs/)")->required();
  sweep_cmd->add_flag("--quiet", sweep.quiet, "no progress bar or summary");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    return app.exit(CLI::CallForHelp());
  } catch (const CLI::CallForAllHelp&) {
    return app.exit(CLI::CallForAllHelp());
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    return error_exit("command line", e.what(), 2);
  }

  try {
    if (run_cmd->parsed()) return cmd_run(run);
    if (scenes_cmd->parsed()) return cmd_scenes();
    if (render_cmd->parsed()) return cmd_render(render);
    if (tetmesh_cmd->parsed()) return cmd_tetmesh(tetmesh);
    if (bench_cmd->parsed()) return cmd_bench(bench);
    if (compare_cmd->parsed()) return cmd_compare(compare);
    if (sweep_cmd->parsed()) return taut_cli::exec_sweep(sweep);
    if (view_cmd->parsed()) return cmd_view(view);
  } catch (const taut::InputError& e) {
    return error_exit(e.where(), e.message(), 2);
  } catch (const std::filesystem::filesystem_error& e) {
    return error_exit(e.path1().string(), e.code().message(), 2);
  } catch (const std::bad_alloc&) {
    // Past the estimate of build_model (the solver, frames kept for --render, a Newton factor):
    // one line and exit 1 (INTERFACE.md), never an abort.
    return error_exit("out of memory", "an allocation failed; make the scene smaller (resolution, segments, cells)", 1);
  } catch (const std::exception& e) {
    return error_exit("", e.what(), 1);
  }
  return 0;
}
