// `taut compare` (include/taut/compare.hpp): the reference's trajectory, then one step per
// solver, budget and frame from the reference's states, measured against the reference.
#include <taut/compare.hpp>
#include <taut/diagnostics.hpp>
#include <taut/error.hpp>
#include <taut/io.hpp>
#include <taut/model.hpp>
#include <taut/potential.hpp>
#include <taut/solver.hpp>

#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include <sys/wait.h>

namespace taut {

namespace {

std::string available_solvers() {
  std::string s;
  for (const auto& info : solver_list()) s += (s.empty() ? "" : ", ") + info.name;
  return s;
}

bool is_registered(const std::string& name) {
  for (const auto& info : solver_list())
    if (info.name == name) return true;
  return false;
}

bool all_finite(const State& s) {
  for (std::size_t i = 0; i < s.position.size(); ++i)
    if (!s.position[i].allFinite() || !s.velocity[i].allFinite()) return false;
  return true;
}

double distance(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  double d2 = 0;
  for (std::size_t i = 0; i < a.size(); ++i) d2 += (a[i] - b[i]).squaredNorm();
  return std::sqrt(d2);
}

std::optional<double> finite_or_empty(double v) {
  if (std::isfinite(v)) return v;
  return std::nullopt;
}

std::optional<double> median(std::vector<double> v) {
  if (v.empty()) return std::nullopt;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::string number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}
std::string number(const std::optional<double>& v) { return v ? number(*v) : std::string(); }
std::string ms(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}
std::string ms(const std::optional<double>& v) { return v ? ms(*v) : std::string(); }

SolverDesc desc_for(const SceneDesc& scene, const std::string& name, int iterations) {
  SolverDesc d = scene.solver;
  d.name = name;
  d.iterations = iterations;
  d.substeps = 1;
  return d;
}

StepOptions step_options(const SceneDesc& scene, int iterations, int threads) {
  StepOptions o;
  o.dt = scene.dt;
  o.substeps = 1;
  o.iterations = iterations;
  o.threads = threads;
  return o;
}

}  // namespace

CompareResult run_compare(const CompareOptions& options) {
  // --- Validation: everything the user can get wrong, before any work. ---
  if (options.frames < 1) throw InputError("--frames", "must be >= 1 (got " + std::to_string(options.frames) + ")");
  if (options.threads < 0) throw InputError("--threads", "must be >= 0 (0: all cores)");
  if (options.iterations.empty()) throw InputError("--iterations", "give at least one iteration count");
  for (int k : options.iterations)
    if (k < 1) throw InputError("--iterations", "iteration counts must be positive integers (got " + std::to_string(k) + ")");
  if (!is_registered(options.reference))
    throw InputError("--reference", "unknown solver '" + options.reference + "' (available: " + available_solvers() + ")");
  bool all = options.solvers.empty();
  std::vector<std::string> names, excluded;
  for (const auto& s : options.solvers) {
    if (s == "all") { all = true; continue; }
    const bool exclude = !s.empty() && s[0] == '-';
    const std::string name = exclude ? s.substr(1) : s;
    if (!is_registered(name))
      throw InputError("--solvers", "unknown solver '" + name + "' (available: " + available_solvers() +
                                        "; or all, and -NAME to leave one out of all)");
    auto& list = exclude ? excluded : names;
    if (std::find(list.begin(), list.end(), name) == list.end()) list.push_back(name);
  }
  if (!excluded.empty() && !all) all = names.empty();  // "-newton" alone: all but newton
  for (const auto& e : excluded) names.erase(std::remove(names.begin(), names.end(), e), names.end());

  CompareResult r;
  SceneDesc scene = options.scene_desc ? *options.scene_desc : load_scene(options.scene, options.overrides);
  bool substeps_set = false;
  for (const auto& o : options.overrides)
    if (o.rfind("solver.substeps=", 0) == 0) substeps_set = true;
  if (scene.solver.substeps != 1) {
    if (substeps_set)
      throw InputError("--set solver.substeps", "taut compare takes one implicit-Euler step per frame (substeps 1), so "
                                                "that x*, y and G belong to one step; make the step smaller with --set dt=...");
    r.notes.push_back("substeps " + std::to_string(scene.solver.substeps) +
                      " -> 1: compare measures one implicit-Euler step of dt per frame");
    scene.solver.substeps = 1;
  }
  if (scene.solver.max_substeps > 1) {
    r.notes.push_back("max_substeps " + std::to_string(scene.solver.max_substeps) +
                      " -> off: compare measures one implicit-Euler step of dt per frame");
    scene.solver.max_substeps = 0;
  }
  scene.frames = options.frames;
  r.scene = scene;
  r.reference = options.reference;
  r.iterations = options.iterations;
  std::sort(r.iterations.begin(), r.iterations.end());
  r.iterations.erase(std::unique(r.iterations.begin(), r.iterations.end()), r.iterations.end());

  const Model model = build_model(scene, &tetrahedralize);
  IncrementalPotential potential(model);
  r.energy = potential.is_energy(r.energy_reason);
  if (!r.energy)
    r.warnings.push_back("grad_norm and G are left empty: G is not the whole problem for this scene (" +
                         r.energy_reason + ")");

  // The reference: with the scene's own iteration setting and tolerance.
  const SolverDesc ref_desc = desc_for(scene, options.reference, scene.solver.iterations);
  std::unique_ptr<Solver> reference;
  try {
    reference = make_solver(ref_desc, model);
  } catch (const InputError& e) {
    throw InputError("--reference " + options.reference,
                     "cannot take scene '" + scene.name + "': " + e.message() +
                         " (the reference must solve the scene exactly: newton takes energies, hard constraints "
                         "and colliders, through its contact barrier)");
  }
  // The compared solvers: each must accept the scene ("all": those that do).
  auto accepts = [&](const std::string& name, std::string& why) {
    try {
      make_solver(desc_for(scene, name, r.iterations.front()), model);
      return true;
    } catch (const InputError& e) {
      why = e.message();
      return false;
    }
  };
  for (const auto& n : names) {
    std::string why;
    if (!accepts(n, why)) throw InputError("--solvers", "solver '" + n + "' cannot take scene '" + scene.name + "': " + why);
  }
  if (all)
    for (const auto& info : solver_list()) {
      if (std::find(names.begin(), names.end(), info.name) != names.end() ||
          std::find(excluded.begin(), excluded.end(), info.name) != excluded.end())
        continue;
      std::string why;
      if (accepts(info.name, why)) names.push_back(info.name);
      else r.notes.push_back("skipped " + info.name + ": " + why);
    }
  if (names.empty()) throw InputError("--solvers", "no solver left to compare");
  r.solvers = names;

  using clock = std::chrono::steady_clock;
  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  const Real h = scene.dt;  // substeps 1
  auto progress = [&](const std::string& s) {
    if (options.progress) options.progress(s);
  };

  // --- 1. The reference trajectory S_0 .. S_N. ---
  progress("reference " + options.reference);
  r.reference_states.push_back(initial_state(model));
  {
    const StepOptions ref_step = step_options(scene, ref_desc.iterations, threads);
    std::vector<int> unconverged;
    double worst = 0;
    for (int f = 1; f <= scene.frames; ++f) {
      const State& start = r.reference_states.back();
      State s = start;
      potential.set_step(start, h);
      const double g_start = r.energy ? potential.gradient_norm(start.position) : 0;
      const auto t0 = clock::now();
      const StepReport report = reference->step(model, s, ref_step);
      const auto t1 = clock::now();
      s.frame = f;
      s.time = f * scene.dt;
      if (!all_finite(s))
        throw SimulationError("frame " + std::to_string(f) + ": the reference '" + options.reference +
                              "' produced a non-finite state (try a smaller dt or more reference iterations)");
      CompareReferenceFrame rf;
      rf.frame = f;
      rf.wall_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
      rf.iterations = report.iterations;
      rf.step_norm = distance(s.position, potential.inertial_target());
      if (r.energy) {
        rf.G = potential.value(s.position);
        rf.grad_norm = potential.gradient_norm(s.position);
        if (g_start > 0) {
          rf.relative_gradient = *rf.grad_norm / g_start;
          if (*rf.relative_gradient > scene.solver.tolerance) {
            unconverged.push_back(f);
            worst = std::max(worst, *rf.relative_gradient);
          }
        }
      }
      rf.max_violation = compute_diagnostics(model, s, report).max_violation;
      r.reference_frames.push_back(rf);
      r.reference_states.push_back(std::move(s));
    }
    if (!unconverged.empty()) {
      std::string frames;
      for (int f : unconverged) frames += (frames.empty() ? "" : ",") + std::to_string(f);
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.3g", worst);
            char tol[32];
      std::snprintf(tol, sizeof tol, "%.3g", scene.solver.tolerance);
      r.warnings.push_back("the reference '" + options.reference + "' did not reach |grad G| <= " + tol +
                           " |grad G(x_n)| at frame(s) " + frames + " (worst " + buf +
                           "): x* is inexact there by about that much; raise --set solver.iterations=... (now " +
                           std::to_string(ref_desc.iterations) +
                           "), or, where |grad G| has reached its round-off floor (stiff materials), loosen "
                           "--set solver.tolerance=...");
    }
  }

  // --- 2. Every solver, budget and frame from the reference's states. ---
  for (const auto& name : r.solvers) {
    for (int k : r.iterations) {
      progress(name + " k=" + std::to_string(k));
      const SolverDesc desc = desc_for(scene, name, k);
      const StepOptions step = step_options(scene, k, threads);
      std::unique_ptr<Solver> solver = make_solver(desc, model);
      std::string failure;  // first failure of this (solver, k), for one warning
      // A discarded warm-up step from frame 0: one-time set-up done lazily in step() (symbolic
      // factorisations, the spectral radius estimate, which the state carries and every frame
      // below reuses) is then not timed. Everything else a solver carries across steps is in
      // State (include/taut/state.hpp), so the steps below are each exactly "one step from
      // S_(f-1)".
      State warm = r.reference_states.front();
      try {
        solver->step(model, warm, step);
      } catch (const InputError&) {
        throw;
      } catch (const std::exception& e) {
        failure = std::string("warm-up step: ") + e.what();
      }
      for (int f = 1; f <= scene.frames; ++f) {
        const State& start = r.reference_states[std::size_t(f - 1)];
        const State& target = r.reference_states[std::size_t(f)];
        CompareRow row;
        row.solver = name;
        row.iterations = k;
        row.frame = f;
        State s = start;
        s.memory.spectral_radius = warm.memory.spectral_radius;
        StepReport report;
        bool ok = true;
        try {
          const auto t0 = clock::now();
          report = solver->step(model, s, step);
          const auto t1 = clock::now();
          row.wall_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
        } catch (const InputError&) {
          throw;
        } catch (const std::exception& e) {
          ok = false;
          if (failure.empty()) failure = "frame " + std::to_string(f) + ": " + e.what();
        }
        s.frame = f;
        s.time = f * scene.dt;
        if (ok && !all_finite(s)) {
          ok = false;
          if (failure.empty()) failure = "frame " + std::to_string(f) + ": non-finite state";
        }
        if (ok) {
          potential.set_step(start, h);
          const double denominator = distance(target.position, potential.inertial_target());
          const double error = distance(s.position, target.position);
          if (denominator > 0) row.rel_error = finite_or_empty(error / denominator);
          if (r.energy) {
            row.G = finite_or_empty(potential.value(s.position));
            row.grad_norm = finite_or_empty(potential.gradient_norm(s.position));
          }
          row.max_violation = finite_or_empty(compute_diagnostics(model, s, report).max_violation);
        }
        r.rows.push_back(row);
      }
      if (!failure.empty())
        r.warnings.push_back(name + " at " + std::to_string(k) + " iterations failed (" + failure +
                             "): its fields are left empty");
    }
  }
  return r;
}

std::vector<CompareSummary> compare_summary(const CompareResult& result) {
  std::vector<CompareSummary> out;
  for (const auto& name : result.solvers)
    for (int k : result.iterations) {
      CompareSummary s;
      s.solver = name;
      s.iterations = k;
      std::vector<double> wall, err, grad;
      for (const auto& row : result.rows) {
        if (row.solver != name || row.iterations != k) continue;
        if (!row.rel_error) { ++s.failed_frames; continue; }
        wall.push_back(row.wall_ms);
        err.push_back(*row.rel_error);
        if (row.grad_norm) grad.push_back(*row.grad_norm);
      }
      s.median_wall_ms = median(wall);
      s.median_rel_error = median(err);
      s.median_grad_norm = median(grad);
      out.push_back(s);
    }
  return out;
}

std::vector<CompareThreshold> compare_thresholds(const std::vector<CompareSummary>& summary,
                                                 const std::vector<double>& thresholds) {
  std::vector<std::string> solvers;
  for (const auto& s : summary)
    if (std::find(solvers.begin(), solvers.end(), s.solver) == solvers.end()) solvers.push_back(s.solver);
  std::vector<CompareThreshold> out;
  for (const auto& name : solvers)
    for (double t : thresholds) {
      CompareThreshold c;
      c.solver = name;
      c.threshold = t;
      for (const auto& s : summary)  // summary is sorted by iterations within a solver
        if (s.solver == name && s.failed_frames == 0 && s.median_rel_error && *s.median_rel_error <= t &&
            (!c.iterations || s.iterations < *c.iterations)) {
          c.iterations = s.iterations;
          c.wall_ms = s.median_wall_ms;
        }
      out.push_back(c);
    }
  return out;
}

std::string compare_csv(const CompareResult& result) {
  std::string out = "solver,iterations,frame,wall_ms,rel_error,grad_norm,G,max_violation\n";
  for (const auto& row : result.rows)
    out += row.solver + "," + std::to_string(row.iterations) + "," + std::to_string(row.frame) + "," + ms(row.wall_ms) +
           "," + number(row.rel_error) + "," + number(row.grad_norm) + "," + number(row.G) + "," +
           number(row.max_violation) + "\n";
  return out;
}

std::string compare_summary_csv(const std::vector<CompareSummary>& summary) {
  std::string out = "solver,iterations,median_wall_ms,median_rel_error,median_grad_norm,failed_frames\n";
  for (const auto& s : summary)
    out += s.solver + "," + std::to_string(s.iterations) + "," + ms(s.median_wall_ms) + "," + number(s.median_rel_error) +
           "," + number(s.median_grad_norm) + "," + std::to_string(s.failed_frames) + "\n";
  return out;
}

std::string compare_reference_csv(const CompareResult& result) {
  std::string out = "frame,wall_ms,iterations,step_norm,grad_norm,G,relative_gradient,max_violation\n";
  for (const auto& f : result.reference_frames)
    out += std::to_string(f.frame) + "," + ms(f.wall_ms) + "," + std::to_string(f.iterations) + "," + number(f.step_norm) +
           "," + number(f.grad_norm) + "," + number(f.G) + "," + number(f.relative_gradient) + "," +
           number(f.max_violation) + "\n";
  return out;
}

std::string compare_gnuplot_script(const CompareResult& result) {
  std::ostringstream g;
  const std::string title = result.scene.name + ": " + std::to_string(result.scene.frames) + " frame(s), dt " +
                            ms(result.scene.dt) + " s, reference " + result.reference;
  g << "# taut compare: " << title << "\n"
    << "# Reads summary.csv (medians over frames of compare.csv) and draws two log-log plots.\n"
    << "# Restyle freely and redraw with:  gnuplot plots.gp\n"
    << "# Relative errors below `floor` (e.g. the reference against itself) are drawn at `floor`.\n"
    << "set datafile separator ','\n"
    << "if (strstrt(GPVAL_TERMINALS, 'pngcairo') > 0) {\n"
    << "  set terminal pngcairo size 960,640 font ',11'\n"
    << "} else {\n"
    << "  set terminal png size 960,640\n"
    << "}\n"
    << "floor = 1e-16\n"
    << "clip(v) = (v > floor ? v : floor)\n"
    << "set logscale xy\n"
    << "set format y '10^{%L}'\n"
    << "set grid xtics ytics mxtics mytics\n"
    << "set key outside right top\n"
    << "set ylabel 'median relative error |x - x*| / |x* - y|'\n"
    << "\n"
    << "set output 'error_vs_iterations.png'\n"
    << "set title '" << title << "' noenhanced\n"
    << "set xlabel 'iterations per step'\n";
  auto sel = [](const std::string& name, const std::string& col) {
    return "(strcol(1) eq '" + name + "' && strcol(6) eq '0' ? " + col + " : 1/0)";
  };
  std::string plot1, plot2;
  for (std::size_t i = 0; i < result.solvers.size(); ++i) {
    const std::string& n = result.solvers[i];
    const std::string style = " with linespoints linestyle " + std::to_string(i + 1) + " title '" + n + "' noenhanced";
    plot1 += std::string(i ? ", \\\n     " : "plot ") + "'summary.csv' using " + sel(n, "$2") + ":(clip($4))" + style;
    plot2 += std::string(i ? ", \\\n     " : "plot ") + "'summary.csv' using " + sel(n, "$3") + ":(clip($4))" + style +
             ", \\\n     '' using " + sel(n, "$3") + ":(clip($4)):2 with labels offset char 0.9,0.6 font ',8' " +
             "textcolor linestyle " + std::to_string(i + 1) + " notitle";
  }
  for (std::size_t i = 0; i < result.solvers.size(); ++i)
    g << "set linetype " << i + 1 << " linewidth 2 pointtype " << (i % 13) + 1 << "\n"
      << "set style line " << i + 1 << " linetype " << i + 1 << "\n";
  g << plot1 << "\n\n"
    << "set output 'error_vs_time.png'\n"
    << "set xlabel 'median wall time per step (ms); labels: iterations'\n"
    << plot2 << "\n"
    << "unset output\n";
  return g.str();
}

namespace {

void write_file(const std::filesystem::path& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw InputError(path.string(), "cannot write the file");
  f << text;
  if (!f) throw InputError(path.string(), "cannot write the file");
}

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

bool png_ok(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::array<unsigned char, 8> magic{};
  f.read(reinterpret_cast<char*>(magic.data()), 8);
  const std::array<unsigned char, 8> png{0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  return f && magic == png;
}

}  // namespace

std::string write_compare(const CompareResult& result, const std::string& dir) {
  namespace fs = std::filesystem;
  const fs::path d(dir);
  std::error_code ec;
  fs::create_directories(d, ec);
  if (ec || !fs::is_directory(d)) throw InputError(dir, "cannot create the output directory");
  write_file(d / "compare.csv", compare_csv(result));
  write_file(d / "summary.csv", compare_summary_csv(compare_summary(result)));
  write_file(d / "reference.csv", compare_reference_csv(result));
  write_file(d / "plots.gp", compare_gnuplot_script(result));
  {
    const Model model = build_model(result.scene, &tetrahedralize);
    fs::create_directories(d / "reference");
    for (const auto& s : result.reference_states)
      write_obj_frame(frame_path((d / "reference").string(), s.frame, "obj"), model, s);
  }
  const char* pngs[] = {"error_vs_iterations.png", "error_vs_time.png"};
  for (const char* p : pngs) fs::remove(d / p, ec);  // never leave an old plot beside new data

  const std::string command = "cd " + shell_quote(d.string()) + " && gnuplot plots.gp 2>&1";
  std::string output;
  int status = -1;
  if (FILE* pipe = popen(command.c_str(), "r")) {
    char buf[512];
    while (std::fgets(buf, sizeof buf, pipe)) output += buf;
    status = pclose(pipe);
  }
  const int code = status != -1 && WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  const std::string redo = "; the data (compare.csv, summary.csv) and plots.gp are written: run `gnuplot plots.gp` in " +
                           dir + " to draw them";
  if (code == 127)
    return "gnuplot not found, no plots drawn (install it: Debian package gnuplot-nox)" + redo;
  if (code != 0) {
    // The first line that names an error, else the first line.
    std::string first;
    std::istringstream lines(output);
    for (std::string line; std::getline(lines, line);) {
      if (first.empty()) first = line;
      if (line.find("rror") != std::string::npos) { first = line; break; }
    }
    return "gnuplot failed (exit " + std::to_string(code) + (first.empty() ? "" : ": " + first) + ")" + redo;
  }
  for (const char* p : pngs)
    if (!png_ok(d / p)) return std::string("gnuplot did not write ") + p + redo;
  return {};
}

}  // namespace taut
