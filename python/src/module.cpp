// taut._taut: the compiled half of the Python module (docs/python.md). It wraps the public C++
// API (include/taut/) and nothing else; python/taut/__init__.py adds the scene as Python data.
//
// Arrays: State positions, velocities and controls are numpy views of the C++ std::vector<Vec3>
// (no copy, per step or ever), each holding a reference to the Python object that owns the
// vector, so the State lives as long as any view of it. A vector a view may point at is never
// reallocated: the step pipeline keeps every size, assignments copy into the existing storage,
// and the one growth allowed (external forces from none to n) leaves only empty views behind.
#include <taut/taut.hpp>

#include <pybind11/eval.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstring>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

namespace py = pybind11;
using taut::Index;
using taut::Model;
using taut::Real;
using taut::State;
using taut::Vec3;

// Vec3 (Eigen::Matrix<double, 3, 1>) is three contiguous doubles with no padding: a
// std::vector<Vec3> is an (n, 3) C-contiguous float64 array of row stride 24 bytes. Eigen pads
// only its fixed-size vectorisable types (16-byte multiples), which Vector3d is not, so
// EIGEN_MAX_ALIGN_BYTES=64 leaves it alone; these asserts hold the views to that.
static_assert(std::is_same_v<Vec3::Scalar, double>);
static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 must be 3 packed doubles (stride 24)");
static_assert(alignof(Vec3) == alignof(double), "Vec3 must not be over-aligned");
static_assert(Vec3::InnerStrideAtCompileTime == 1);
static_assert(sizeof(std::array<Index, 3>) == 3 * sizeof(Index) && sizeof(std::array<Index, 4>) == 4 * sizeof(Index));

namespace {

// A SimulationError with the `where` the Python exception carries (the scene's source, as the
// command line's `taut: error: <where>: <what>` line).
struct SimulationFailure : std::runtime_error {
  SimulationFailure(std::string w, std::string m) : std::runtime_error(w + ": " + m), where(std::move(w)), message(std::move(m)) {}
  std::string where, message;
};

// The exception types, created once in the module (Python code, so that `where` and `message`
// are plain attributes) and kept for the interpreter's lifetime.
PyObject* g_input_error = nullptr;
PyObject* g_simulation_error = nullptr;

void raise(PyObject* type, const std::string& where, const std::string& message) {
  py::object e = py::reinterpret_borrow<py::object>(type)(where, message);
  PyErr_SetObject(type, e.ptr());
}

template <class T>
py::array_t<T> view(T* data, std::vector<py::ssize_t> shape, std::vector<py::ssize_t> strides, py::handle base,
                    bool writeable) {
  static T empty{};  // a view of no elements still needs a pointer (numpy would allocate otherwise)
  py::array_t<T> a(std::move(shape), std::move(strides), data ? data : &empty, base);
  if (!writeable || !data) a.attr("setflags")(py::arg("write") = false);
  return a;
}

py::array_t<double> vec3_view(std::vector<Vec3>& v, py::handle base, bool writeable = true) {
  return view<double>(v.empty() ? nullptr : v.data()->data(), {py::ssize_t(v.size()), 3},
                      {py::ssize_t(sizeof(Vec3)), py::ssize_t(sizeof(double))}, base, writeable);
}
py::array_t<double> vec3_view(const std::vector<Vec3>& v, py::handle base) {
  return vec3_view(const_cast<std::vector<Vec3>&>(v), base, false);
}
template <class T>
py::array_t<T> scalar_view(const std::vector<T>& v, py::handle base) {
  return view<T>(v.empty() ? nullptr : const_cast<T*>(v.data()), {py::ssize_t(v.size())}, {py::ssize_t(sizeof(T))},
                 base, false);
}
template <std::size_t N>
py::array_t<Index> index_view(const std::vector<std::array<Index, N>>& v, py::handle base) {
  return view<Index>(v.empty() ? nullptr : const_cast<Index*>(v.data()->data()), {py::ssize_t(v.size()), py::ssize_t(N)},
                     {py::ssize_t(sizeof(std::array<Index, N>)), py::ssize_t(sizeof(Index))}, base, false);
}

// Copies an (n, 3) array into `v` without reallocating it (views of it stay valid).
void assign_vec3(std::vector<Vec3>& v, const py::array_t<double, py::array::forcecast>& a, const std::string& where) {
  if (a.ndim() != 2 || a.shape(1) != 3 || std::size_t(a.shape(0)) != v.size())
    throw taut::InputError(where, "expected an array of shape (" + std::to_string(v.size()) + ", 3), got shape " +
                                      py::str(py::tuple(py::cast(std::vector<py::ssize_t>(a.shape(), a.shape() + a.ndim())))).cast<std::string>());
  const auto r = a.unchecked<2>();
  for (std::size_t i = 0; i < v.size(); ++i)
    for (int k = 0; k < 3; ++k) v[i][k] = r(py::ssize_t(i), k);
}

py::array_t<double> vec3_array(const Vec3& v) {
  py::array_t<double> a(3);
  for (int k = 0; k < 3; ++k) a.mutable_at(k) = v[k];
  return a;
}

// The solver as Python sees it: the C++ solver, the scene's step options (the defaults of
// step()), the scene's source (the `where` of its errors) and what residuals() needs.
struct PySolver {
  std::unique_ptr<taut::Solver> solver;
  taut::StepOptions defaults;
  std::string source;
  const Model* stepped_model = nullptr;  // the model of the last step (residuals need its StepData)
  std::uint64_t stepped_revision = 0;
};

std::string non_finite_message(const Model& model, const State& state, Index bad) {
  const taut::ObjectRange& o = model.object_of(bad);
  return "frame " + std::to_string(state.frame) + ": object '" + o.name + "': particle " +
         std::to_string(bad - o.first_particle) +
         " has a non-finite position or velocity (try more substeps or a smaller dt)";
}

void check_state(const Model& model, const State& state) {
  if (state.position.size() != model.particle_count() || state.velocity.size() != model.particle_count())
    throw taut::InputError("state", "has " + std::to_string(state.position.size()) + " particles, the model " +
                                        std::to_string(model.particle_count()));
}

const char* status_name(taut::StepStatus s) { return s == taut::StepStatus::ok ? "ok" : "non_finite"; }

std::vector<std::string> warning_names(std::uint32_t bits) {
  std::vector<std::string> names;
  if (bits & taut::warning_not_converged) names.emplace_back("not_converged");
  return names;
}

const char* object_type_name(taut::ObjectType t) {
  switch (t) {
    case taut::ObjectType::rope: return "rope";
    case taut::ObjectType::cloth: return "cloth";
    case taut::ObjectType::mesh: return "mesh";
    case taut::ObjectType::box: return "box";
  }
  return "?";
}

py::dict diagnostics_dict(const taut::FrameDiagnostics& d) {
  py::dict r;
  r["frame"] = d.frame;
  r["time"] = d.time;
  r["wall_ms"] = d.wall_ms;
  r["kinetic_energy"] = d.kinetic_energy;
  r["potential_energy"] = d.potential_energy;
  r["elastic_energy"] = d.elastic_energy;
  r["max_violation"] = d.max_violation;
  r["residual"] = d.residual;
  r["constraint_residual"] = d.constraint_residual;
  r["center_of_mass"] = vec3_array(d.center_of_mass);
  r["bbox_min"] = vec3_array(d.bbox_min);
  r["bbox_max"] = vec3_array(d.bbox_max);
  r["mean_edge_strain"] = d.mean_edge_strain;
  r["contacts"] = d.contacts;
  return r;
}

// Diagnostics of frames 0..N as arrays, one per field.
py::dict diagnostics_arrays(const std::vector<taut::FrameDiagnostics>& frames) {
  const auto n = py::ssize_t(frames.size());
  py::array_t<int> frame(n);
  py::array_t<double> time(n), wall(n), ke(n), pe(n), ee(n), viol(n), res(n), cres(n), strain(n);
  py::array_t<std::int64_t> contacts(n);
  py::array_t<double> com({n, py::ssize_t(3)}), lo({n, py::ssize_t(3)}), hi({n, py::ssize_t(3)});
  for (py::ssize_t f = 0; f < n; ++f) {
    const auto& d = frames[std::size_t(f)];
    frame.mutable_at(f) = d.frame;
    time.mutable_at(f) = d.time;
    wall.mutable_at(f) = d.wall_ms;
    ke.mutable_at(f) = d.kinetic_energy;
    pe.mutable_at(f) = d.potential_energy;
    ee.mutable_at(f) = d.elastic_energy;
    viol.mutable_at(f) = d.max_violation;
    res.mutable_at(f) = d.residual;
    cres.mutable_at(f) = d.constraint_residual;
    strain.mutable_at(f) = d.mean_edge_strain;
    contacts.mutable_at(f) = std::int64_t(d.contacts);
    for (int k = 0; k < 3; ++k) {
      com.mutable_at(f, k) = d.center_of_mass[k];
      lo.mutable_at(f, k) = d.bbox_min[k];
      hi.mutable_at(f, k) = d.bbox_max[k];
    }
  }
  py::dict r;
  r["frame"] = frame;
  r["time"] = time;
  r["wall_ms"] = wall;
  r["kinetic_energy"] = ke;
  r["potential_energy"] = pe;
  r["elastic_energy"] = ee;
  r["max_violation"] = viol;
  r["residual"] = res;
  r["constraint_residual"] = cres;
  r["center_of_mass"] = com;
  r["bbox_min"] = lo;
  r["bbox_max"] = hi;
  r["mean_edge_strain"] = strain;
  r["contacts"] = contacts;
  return r;
}

double optional_or_nan(const std::optional<double>& v) { return v ? *v : std::nan(""); }

}  // namespace

PYBIND11_MODULE(_taut, m) {
  m.doc() = "The compiled part of taut (import taut, not this): the C++ API's Model, State, Solver and step.";
  m.attr("__version__") = taut::version();

  // --- Exceptions -----------------------------------------------------------------------------
  py::dict ns;
  ns["__name__"] = "taut";
  py::exec(R"py(
class TautError(Exception):
    """Base of taut's errors: ``where`` names the place (file and JSON path, file:line, an
    argument, or the scene of a failed simulation), ``message`` says what is wrong."""

    def __init__(self, where, message):
        super().__init__(f"{where}: {message}" if where else message)
        self.where = where
        self.message = message

    def __reduce__(self):
        return (type(self), (self.where, self.message))


class InputError(TautError, ValueError):
    """Bad input (the command line's exit 2): a scene key, an override, a mesh line, a state of
    the wrong size, an argument. ``where`` is e.g. ``scenes/rope.json:objects[0].material.young``
    or ``--set dt``; nothing was simulated or written."""


class SimulationError(TautError, RuntimeError):
    """The simulation failed numerically (the command line's exit 1): a non-finite position or
    velocity, or a solver's factorisation. ``where`` is the scene's source, ``message`` names
    the frame, the object and the particle."""
)py", ns, ns);
  for (const char* name : {"TautError", "InputError", "SimulationError"}) m.attr(name) = ns[name];
  // Held for the interpreter's lifetime (released, never decremented: no destructor at exit).
  g_input_error = py::object(ns["InputError"]).release().ptr();
  g_simulation_error = py::object(ns["SimulationError"]).release().ptr();
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const taut::InputError& e) {
      raise(g_input_error, e.where(), e.message());
    } catch (const SimulationFailure& e) {
      raise(g_simulation_error, e.where, e.message);
    } catch (const taut::SimulationError& e) {
      raise(g_simulation_error, "", e.what());
    }
  });

  // --- Scenes ---------------------------------------------------------------------------------
  m.def(
      "read_scene_source",
      [](const std::string& name) {
        taut::SceneSource s = taut::read_scene_source(name);
        return py::make_tuple(s.text, s.where, s.base_dir);
      },
      py::arg("name_or_path"),
      "(text, where, base_dir) of a .json file or built-in scene, as load_scene reads it.");
  m.def("override_scene_json", &taut::override_scene_json, py::arg("text"), py::arg("where"), py::arg("overrides"),
        "Applies PATH=VALUE overrides (the command line's --set) to scene JSON text; returns the JSON text.");
  m.def(
      "builtin_scenes",
      [] {
        std::vector<std::pair<std::string, std::string>> r;
        for (const auto& b : taut::list_builtin_scenes()) r.emplace_back(b.name, b.description);
        return r;
      },
      "The built-in scenes as (name, description) pairs.");

  py::class_<taut::SceneDesc>(m, "SceneDesc",
                              "A validated scene (defaults filled in, SI units): what Scene.validate() returns. "
                              "Read-only; edit the Scene's data instead.")
      .def_readonly("name", &taut::SceneDesc::name, "the scene name (the default output folder out/<name>/)")
      .def_readonly("source", &taut::SceneDesc::source, "the file, or builtin:<name>, or the Scene's where")
      .def_readonly("dt", &taut::SceneDesc::dt, "frame time step, s")
      .def_readonly("frames", &taut::SceneDesc::frames, "frames to simulate after frame 0")
      .def_readonly("damping", &taut::SceneDesc::damping, "per second")
      .def_property_readonly("gravity", [](const taut::SceneDesc& s) { return vec3_array(s.gravity); }, "m/s^2")
      .def_property_readonly(
          "solver",
          [](const taut::SceneDesc& s) {
            py::dict d;
            d["name"] = s.solver.name;
            d["scheme"] = s.solver.scheme;
            d["iterations"] = s.solver.iterations;
            d["substeps"] = s.solver.substeps;
            d["relaxation"] = s.solver.relaxation;
            d["tolerance"] = s.solver.tolerance;
            return d;
          },
          "the solver block's main settings (name, scheme, iterations, substeps, relaxation, tolerance)")
      .def_property_readonly(
          "objects",
          [](const taut::SceneDesc& s) {
            std::vector<std::string> names;
            for (const auto& o : s.objects) names.push_back(o.name);
            return names;
          },
          "the objects' names, in scene order")
      .def("__repr__", [](const taut::SceneDesc& s) { return "<taut.SceneDesc '" + s.name + "' from " + s.source + ">"; });

  m.def("parse_scene", &taut::parse_scene, py::arg("text"), py::arg("where"), py::arg("base_dir"),
        py::arg("overrides") = std::vector<std::string>{},
        "Parses and validates scene JSON text (InputError naming where and the JSON path).");

  // --- Model ----------------------------------------------------------------------------------
  py::class_<taut::ObjectRange>(m, "ObjectRange",
                                "One scene object's slice of the particle arrays and its surface (read-only).")
      .def_readonly("name", &taut::ObjectRange::name, "the object's name in the scene")
      .def_property_readonly("type", [](const taut::ObjectRange& o) { return object_type_name(o.type); },
                             "rope, cloth, mesh or box")
      .def_readonly("first_particle", &taut::ObjectRange::first_particle, "global index of its first particle")
      .def_readonly("particle_count", &taut::ObjectRange::particle_count, "its number of particles")
      .def_property_readonly(
          "particles",
          [](const taut::ObjectRange& o) { return py::slice(o.first_particle, o.first_particle + o.particle_count, 1); },
          "slice of the global particle indices: state.position[obj.particles]")
      .def_property_readonly("triangles", [](py::object self) { return index_view(self.cast<const taut::ObjectRange&>().triangles, self); },
                             "(m, 3) int32 global particle indices (cloth, mesh, solids' surface: empty for ropes)")
      .def_property_readonly("polyline", [](py::object self) { return scalar_view(self.cast<const taut::ObjectRange&>().polyline, self); },
                             "int32 global particle indices along a rope (empty otherwise)")
      .def_property_readonly("tetrahedra", [](py::object self) { return index_view(self.cast<const taut::ObjectRange&>().tetrahedra, self); },
                             "(m, 4) int32 global particle indices (solids)")
      .def("__repr__", [](const taut::ObjectRange& o) {
        return "<taut.ObjectRange '" + o.name + "' " + object_type_name(o.type) + ", particles " +
               std::to_string(o.first_particle) + ".." + std::to_string(o.first_particle + o.particle_count) + ">";
      });

  py::class_<Model>(m, "Model",
                    "The immutable model built from a scene (particles, masses, constraint batches, colliders). "
                    "Its arrays are read-only numpy views. Make one with taut.build_model(scene).")
      .def_readonly("scene_name", &Model::scene_name, "the name of the scene it was built from")
      .def_property_readonly("particle_count", &Model::particle_count, "n, the number of particles")
      .def("__len__", &Model::particle_count)
      .def_property_readonly("rest_position", [](py::object self) { return vec3_view(self.cast<const Model&>().rest_position, self); },
                             "(n, 3) initial positions, m")
      .def_property_readonly("initial_velocity", [](py::object self) { return vec3_view(self.cast<const Model&>().initial_velocity, self); },
                             "(n, 3) m/s")
      .def_property_readonly("mass", [](py::object self) { return scalar_view(self.cast<const Model&>().mass, self); },
                             "(n) lumped mass, kg (kept for pinned particles too)")
      .def_property_readonly("inverse_mass", [](py::object self) { return scalar_view(self.cast<const Model&>().inverse_mass, self); },
                             "(n) 1/kg, 0 for hard-pinned (kinematic) particles")
      .def_property_readonly("kinematic", [](py::object self) { return scalar_view(self.cast<const Model&>().kinematic, self); },
                             "(k) int32 particle index of each kinematic particle: state.controls.kinematic_target[j] "
                             "is the target of particle kinematic[j]")
      .def_property_readonly("pin_particle", [](py::object self) { return scalar_view(self.cast<const Model&>().pins.particle, self); },
                             "(p) int32 particle of each compliant pin: state.controls.pin_target[j] is its target")
      .def_property_readonly("pin_compliance", [](py::object self) { return scalar_view(self.cast<const Model&>().pins.compliance, self); },
                             "(p) compliance of each compliant pin, m/N")
      .def_property_readonly("objects", [](py::object self) {
        py::list l;
        for (const auto& o : self.cast<const Model&>().objects) l.append(py::cast(o, py::return_value_policy::reference_internal, self));
        return l; }, "the objects (ObjectRange), in scene order")
      .def(
          "object",
          [](py::object self, const std::string& name) {
            for (const auto& o : self.cast<const Model&>().objects)
              if (o.name == name) return py::cast(o, py::return_value_policy::reference_internal, self);
            throw taut::InputError("object", "no object named '" + name + "'");
          },
          py::arg("name"), "The object (ObjectRange) of that name; InputError if there is none.")
      .def_property_readonly("gravity", [](const Model& md) { return vec3_array(md.gravity); }, "m/s^2")
      .def_readonly("damping", &Model::damping, "per second: v <- exp(-damping h) v each substep")
      .def_property_readonly("colliders", [](const Model& md) { return md.colliders.size(); }, "number of colliders")
      .def_property_readonly("constraint_counts", &taut::constraint_counts, "constraints by type")
      .def("__repr__", [](const Model& md) {
        return "<taut.Model '" + md.scene_name + "': " + std::to_string(md.particle_count()) + " particles, " +
               std::to_string(md.objects.size()) + " object(s)>";
      });

  m.def(
      "build_model",
      [](const taut::SceneDesc& scene) {
        py::gil_scoped_release release;
        return taut::build_model(scene, &taut::tetrahedralize);
      },
      py::arg("scene"), "Builds the Model of a validated SceneDesc (tetrahedralising with Gmsh where the scene asks).");

  // --- State ----------------------------------------------------------------------------------
  py::class_<taut::Controls>(m, "Controls",
                             "Inputs of the next step, settable between steps. Arrays are writable views into the "
                             "State: write them in place (controls.pin_target[0] = (x, y, z)) or assign a whole "
                             "array of the same shape. A pin with a scene `motion` overrides its entries.")
      .def_property(
          "kinematic_target", [](py::object self) { return vec3_view(self.cast<taut::Controls&>().kinematic_target, self); },
          [](taut::Controls& c, const py::array_t<double, py::array::forcecast>& a) {
            assign_vec3(c.kinematic_target, a, "controls.kinematic_target");
          },
          "(k, 3) where each kinematic (hard-pinned) particle model.kinematic[j] is at the end of the next step, m; "
          "substeps follow the straight line from where it is")
      .def_property(
          "pin_target", [](py::object self) { return vec3_view(self.cast<taut::Controls&>().pin_target, self); },
          [](taut::Controls& c, const py::array_t<double, py::array::forcecast>& a) {
            assign_vec3(c.pin_target, a, "controls.pin_target");
          },
          "(p, 3) target of each compliant pin (particle model.pin_particle[j]), held over the next step, m")
      .def_property(
          "external_force",
          [](py::object self) -> py::object {
            auto& f = self.cast<taut::Controls&>().external_force;
            if (f.empty()) return py::none();
            return vec3_view(f, self);
          },
          [](taut::Controls& c, const py::object& value) {
            if (value.is_none()) {
              if (c.external_force.empty()) return;
              // Freeing the storage would leave views of it dangling.
              throw taut::InputError("controls.external_force", "cannot be removed once set; write zeros instead");
            }
            const auto a = value.cast<py::array_t<double, py::array::forcecast>>();
            if (c.external_force.empty()) {
              if (a.ndim() != 2 || a.shape(1) != 3 || a.shape(0) < 1)
                throw taut::InputError("controls.external_force", "expected an (n, 3) array of forces, N");
              c.external_force.resize(std::size_t(a.shape(0)));  // the only growth: earlier views were empty
            }
            assign_vec3(c.external_force, a, "controls.external_force");
          },
          "(n, 3) external force on each particle, N, added to gravity in the prediction; None until assigned "
          "(assign an (n, 3) array once, then write it in place)");

  py::class_<State>(m, "State",
                    "Everything that changes during a run: positions, velocities, time, frame, controls, and what a "
                    "solver carries between steps. position and velocity are writable (n, 3) float64 numpy views of "
                    "the C++ state (no copy): a write is what the next step starts from. Make one with "
                    "taut.initial_state(model); copy() restarts exactly.")
      .def_property(
          "position", [](py::object self) { return vec3_view(self.cast<State&>().position, self); },
          [](State& s, const py::array_t<double, py::array::forcecast>& a) { assign_vec3(s.position, a, "state.position"); },
          "(n, 3) float64 view of the positions, m (writable; assigning copies into it)")
      .def_property(
          "velocity", [](py::object self) { return vec3_view(self.cast<State&>().velocity, self); },
          [](State& s, const py::array_t<double, py::array::forcecast>& a) { assign_vec3(s.velocity, a, "state.velocity"); },
          "(n, 3) float64 view of the velocities, m/s (writable)")
      .def_readwrite("time", &State::time, "s")
      .def_readwrite("frame", &State::frame, "frames stepped since frame 0")
      .def_property_readonly(
          "controls", [](State& s) -> taut::Controls& { return s.controls; }, py::return_value_policy::reference_internal,
          "the Controls of the next step (kinematic and compliant pin targets, external forces)")
      .def_property_readonly("particle_count", [](const State& s) { return s.position.size(); }, "n, the number of particles")
      .def("__len__", [](const State& s) { return s.position.size(); })
      .def("copy", [](const State& s) { return State(s); }, "A deep copy (controls and solver memory included).")
      .def("__copy__", [](const State& s) { return State(s); })
      .def("__deepcopy__", [](const State& s, py::dict) { return State(s); }, py::arg("memo"))
      .def("__repr__", [](const State& s) {
        return "<taut.State frame " + std::to_string(s.frame) + ", t = " + py::str(py::float_(s.time)).cast<std::string>() +
               " s, " + std::to_string(s.position.size()) + " particles>";
      });

  m.def("initial_state", &taut::initial_state, py::arg("model"),
        "Frame 0 of a model: rest positions, initial velocities, controls at the model's targets.");

  // --- Step -----------------------------------------------------------------------------------
  py::class_<taut::StepReport>(m, "StepReport", "What a step reports about its last substep.")
      .def_property_readonly("status", [](const taut::StepReport& r) { return status_name(r.status); },
                             "'ok' or 'non_finite' (a position or velocity became NaN or Inf: see bad_particle)")
      .def_property_readonly("ok", [](const taut::StepReport& r) { return r.status == taut::StepStatus::ok; }, "status == 'ok'")
      .def_readonly("bad_particle", &taut::StepReport::bad_particle, "status non_finite: the first such particle, else -1")
      .def_readonly("warnings", &taut::StepReport::warnings, "StepWarning bits over every substep (see warning_names)")
      .def_property_readonly("warning_names", [](const taut::StepReport& r) { return warning_names(r.warnings); },
                             "the warnings by name, e.g. ['not_converged']")
      .def_readonly("contacts", &taut::StepReport::contacts, "contact candidates of the last substep")
      .def_readonly("iterations", &taut::StepReport::iterations, "iterations done in the last substep")
      .def_readonly("substeps", &taut::StepReport::substeps,
                    "substeps the step took (the scene's, or more with solver.max_substeps)")
      .def_readonly("primal_residual", &taut::StepReport::primal_residual, "filled by Solver.residuals(), kg m")
      .def_readonly("constraint_residual", &taut::StepReport::constraint_residual, "filled by Solver.residuals()")
      .def("__repr__", [](const taut::StepReport& r) {
        std::string w;
        for (const auto& n : warning_names(r.warnings)) w += (w.empty() ? "" : ",") + n;
        return std::string("<taut.StepReport ") + status_name(r.status) + ", contacts " + std::to_string(r.contacts) +
               ", iterations " + std::to_string(r.iterations) + (w.empty() ? "" : ", warnings " + w) + ">";
      });

  py::class_<PySolver>(m, "Solver",
                       "A solver from the registry, made for a scene and model by taut.make_solver(scene, model). "
                       "It keeps no model: step() takes the model and the state.")
      .def_property_readonly("name", [](const PySolver& s) { return s.solver->name(); }, "the registry name (xpbd, newton, ...)")
      .def_property_readonly("residual_name", [](const PySolver& s) { return s.solver->residual_name(); },
                             "what residuals() reports as primal_residual")
      .def_property_readonly("dt", [](const PySolver& s) { return s.defaults.dt; }, "the scene's dt: step()'s default")
      .def_property_readonly("substeps", [](const PySolver& s) { return s.defaults.substeps; }, "the scene's substeps")
      .def_property_readonly("iterations", [](const PySolver& s) { return s.defaults.iterations; }, "the scene's iterations")
      .def(
          "step",
          [](PySolver& s, const Model& model, State& state, std::optional<double> dt, std::optional<int> substeps,
             std::optional<int> iterations, int threads, bool check) {
            taut::StepOptions o = s.defaults;
            if (dt) {
              if (!(std::isfinite(*dt) && *dt > 0)) throw taut::InputError("dt", "must be a positive number of seconds");
              o.dt = *dt;
            }
            if (substeps) {
              if (*substeps < 1) throw taut::InputError("substeps", "must be >= 1");
              o.substeps = *substeps;
            }
            if (iterations) {
              if (*iterations < 1) throw taut::InputError("iterations", "must be >= 1");
              o.iterations = *iterations;
            }
            if (threads < 0) throw taut::InputError("threads", "must be >= 0 (0: all cores)");
            o.threads = threads;
            taut::StepReport report;
            try {
              py::gil_scoped_release release;
              report = taut::step_frame(*s.solver, model, state, o);
            } catch (const taut::SimulationError& e) {
              throw SimulationFailure{s.source, "frame " + std::to_string(state.frame + 1) + ": " + e.what()};
            }
            s.stepped_model = &model;
            s.stepped_revision = model.revision;
            if (check && report.status == taut::StepStatus::non_finite)
              throw SimulationFailure{s.source, non_finite_message(model, state, report.bad_particle)};
            return report;
          },
          py::arg("model"), py::arg("state"), py::kw_only(), py::arg("dt") = py::none(), py::arg("substeps") = py::none(),
          py::arg("iterations") = py::none(), py::arg("threads") = 0, py::arg("check") = true,
          R"doc(Advances ``state`` by one frame of ``dt`` through taut's step pipeline, in place.

Each of ``substeps`` substeps (h = dt / substeps) predicts (inertia, gravity, external forces,
kinematic and pin targets from ``state.controls``), finds contacts, runs this solver's solve
with ``iterations`` iterations and updates the velocities; then positions and velocities are
checked for NaN/Inf. ``state.frame`` goes up by one and ``state.time`` by dt (exactly
frame * dt while dt stays the same, as in ``taut run``), so stepping a scene's defaults from
``taut.initial_state(model)`` gives the same bits as ``taut run``. dt, substeps and iterations
default to the scene's; threads 0 uses every core (results do not depend on it). The GIL is
released while it runs, so other Python threads go on; a Solver holds the step's scratch, so
threads that step at the same time need a Solver (and a State) each.

Returns the StepReport (status, warnings, contacts, iterations). With check=True (default) a
non-finite state raises taut.SimulationError naming the frame, object and particle; with
check=False the report says so (status 'non_finite', bad_particle). A state that does not fit
the model raises taut.InputError (where 'state').)doc")
      .def(
          "residuals",
          [](PySolver& s, const Model& model, const State& state, taut::StepReport& report) {
            if (s.stepped_model != &model || s.stepped_revision != model.revision)
              throw taut::InputError("residuals", "step() this model first: the residuals are those of its last step");
            check_state(model, state);
            py::gil_scoped_release release;
            s.solver->residuals(model, state, report);
          },
          py::arg("model"), py::arg("state"), py::arg("report"),
          "Fills report.primal_residual and report.constraint_residual for the last step() (a full extra pass over "
          "the constraints, kept out of step() as in taut run).")
      .def("__repr__", [](const PySolver& s) { return "<taut.Solver " + s.solver->name() + ">"; });

  m.def(
      "make_solver",
      [](const taut::SceneDesc& scene, const Model& model) {
        PySolver s;
        try {
          s.solver = taut::make_solver(scene.solver, model);
        } catch (const taut::InputError& e) {  // name the scene, as taut run does
          throw taut::InputError(scene.source + ":" + e.where(), e.message());
        }
        s.defaults = taut::step_options(scene);
        s.source = scene.source;
        return s;
      },
      py::arg("scene"), py::arg("model"), "Creates the scene's solver (solver.name, scheme, ...) for the model.");

  m.def(
      "diagnostics",
      [](const Model& model, const State& state, const std::optional<taut::StepReport>& report) {
        check_state(model, state);
        return diagnostics_dict(taut::compute_diagnostics(model, state, report ? *report : taut::StepReport{}));
      },
      py::arg("model"), py::arg("state"), py::arg("report") = py::none(),
      "The frame's diagnostics as taut run's stats report them: kinetic_energy, potential_energy (gravity + elastic), "
      "elastic_energy (J), max_violation, residual and constraint_residual (from the report), center_of_mass, bbox_min, "
      "bbox_max, mean_edge_strain, contacts (of the report's last substep; 0 without a report).");

  m.def(
      "solver_list",
      [] {
        std::vector<std::pair<std::string, std::string>> r;
        for (const auto& s : taut::solver_list()) r.emplace_back(s.name, s.description);
        return r;
      },
      "Every registered solver as (name, description).");
  m.def("scheme_list", &taut::scheme_list, "Iteration schemes the position-based solvers accept.");
  m.def("frame_formats", &taut::frame_formats, "Frame formats run() writes: obj, ply, vtu, pc2.");

  // --- Run and compare ------------------------------------------------------------------------
  m.def(
      "run",
      [](const taut::SceneDesc& scene, const std::string& out, const std::vector<std::string>& formats, int threads,
         bool positions, const std::string& stats) {
        if (threads < 0) throw taut::InputError("threads", "must be >= 0 (0: all cores)");
        taut::RunOptions options;
        options.out_dir = out;
        options.formats = formats;
        options.threads = threads;
        std::vector<taut::FrameDiagnostics> frames;
        std::vector<double> xs;
        std::size_t n = 0;
        options.on_frame = [&](const State& s, const taut::FrameDiagnostics& d) {
          frames.push_back(d);
          if (positions && !s.position.empty()) {
            n = s.position.size();
            xs.insert(xs.end(), s.position.front().data(), s.position.front().data() + 3 * n);
          }
        };
        taut::RunInfo info;
        std::optional<std::string> failure;
        try {
          py::gil_scoped_release release;
          taut::run_simulation(scene, options, info);
        } catch (const taut::SimulationError& e) {
          failure = e.what();
        }
        if (!stats.empty()) {  // written after a failure too, as taut run --stats
          std::FILE* f = std::fopen(stats.c_str(), "wb");
          const std::string text = taut::stats_json(info);
          if (!f || std::fwrite(text.data(), 1, text.size(), f) != text.size() || std::fclose(f) != 0)
            throw taut::InputError(stats, "cannot write the statistics file");
        }
        if (failure) throw SimulationFailure{scene.source, *failure};
        py::dict r = diagnostics_arrays(frames);
        r["scene"] = info.scene;
        r["solver"] = info.solver.name;
        r["residual_name"] = info.residual_name;
        r["particles"] = info.particles;
        r["frames"] = scene.frames;
        r["total_wall_s"] = info.total_wall_s;
        r["simulate_wall_s"] = info.simulate_wall_s;
        r["constraint_counts"] = info.constraint_counts;
        r["color_counts"] = info.color_counts;
        if (positions) {
          py::array_t<double> p({py::ssize_t(frames.size()), py::ssize_t(n), py::ssize_t(3)});
          if (!xs.empty()) std::memcpy(p.mutable_data(), xs.data(), xs.size() * sizeof(double));
          r["positions"] = p;
        }
        return r;
      },
      py::arg("scene"), py::arg("out") = "", py::arg("formats") = std::vector<std::string>{"obj"}, py::arg("threads") = 0,
      py::arg("positions") = false, py::arg("stats") = "", "The run loop of taut run (see taut.run).");

  m.def(
      "compare",
      [](const taut::SceneDesc& scene, const std::vector<std::string>& solvers, const std::string& reference, int frames,
         const std::vector<int>& iterations, int threads, const std::string& out) {
        taut::CompareOptions o;
        o.scene_desc = scene;
        o.solvers = solvers;
        o.reference = reference;
        o.frames = frames;
        o.iterations = iterations;
        o.threads = threads;
        taut::CompareResult c;
        std::vector<taut::CompareSummary> summary;
        std::string plot_warning;
        try {
          py::gil_scoped_release release;
          c = taut::run_compare(o);
          summary = taut::compare_summary(c);
          if (!out.empty()) plot_warning = taut::write_compare(c, out);
        } catch (const taut::SimulationError& e) {
          throw SimulationFailure{scene.source, e.what()};
        }
        py::dict r;
        r["scene"] = c.scene.name;
        r["reference"] = c.reference;
        r["solvers"] = c.solvers;
        r["iterations"] = c.iterations;
        r["energy"] = c.energy;
        r["energy_reason"] = c.energy_reason;
        r["notes"] = c.notes;
        r["warnings"] = c.warnings;
        if (!out.empty()) r["plot_warning"] = plot_warning;
        {
          const auto n = py::ssize_t(c.rows.size());
          py::list solver;
          py::array_t<int> its(n), frame(n);
          py::array_t<double> wall(n), rel(n), grad(n), G(n), viol(n);
          for (py::ssize_t i = 0; i < n; ++i) {
            const auto& row = c.rows[std::size_t(i)];
            solver.append(row.solver);
            its.mutable_at(i) = row.iterations;
            frame.mutable_at(i) = row.frame;
            wall.mutable_at(i) = row.wall_ms;
            rel.mutable_at(i) = optional_or_nan(row.rel_error);
            grad.mutable_at(i) = optional_or_nan(row.grad_norm);
            G.mutable_at(i) = optional_or_nan(row.G);
            viol.mutable_at(i) = optional_or_nan(row.max_violation);
          }
          py::dict rows;
          rows["solver"] = solver;
          rows["iterations"] = its;
          rows["frame"] = frame;
          rows["wall_ms"] = wall;
          rows["rel_error"] = rel;
          rows["grad_norm"] = grad;
          rows["G"] = G;
          rows["max_violation"] = viol;
          r["rows"] = rows;
        }
        {
          const auto n = py::ssize_t(summary.size());
          py::list solver;
          py::array_t<int> its(n), failed(n);
          py::array_t<double> wall(n), rel(n), grad(n);
          for (py::ssize_t i = 0; i < n; ++i) {
            const auto& s = summary[std::size_t(i)];
            solver.append(s.solver);
            its.mutable_at(i) = s.iterations;
            failed.mutable_at(i) = s.failed_frames;
            wall.mutable_at(i) = optional_or_nan(s.median_wall_ms);
            rel.mutable_at(i) = optional_or_nan(s.median_rel_error);
            grad.mutable_at(i) = optional_or_nan(s.median_grad_norm);
          }
          py::dict d;
          d["solver"] = solver;
          d["iterations"] = its;
          d["median_wall_ms"] = wall;
          d["median_rel_error"] = rel;
          d["median_grad_norm"] = grad;
          d["failed_frames"] = failed;
          r["summary"] = d;
        }
        {
          const auto n = py::ssize_t(c.reference_frames.size());
          py::array_t<int> frame(n), its(n);
          py::array_t<double> wall(n), step(n), grad(n), G(n), relg(n), viol(n);
          for (py::ssize_t i = 0; i < n; ++i) {
            const auto& f = c.reference_frames[std::size_t(i)];
            frame.mutable_at(i) = f.frame;
            its.mutable_at(i) = f.iterations;
            wall.mutable_at(i) = f.wall_ms;
            step.mutable_at(i) = f.step_norm;
            grad.mutable_at(i) = optional_or_nan(f.grad_norm);
            G.mutable_at(i) = optional_or_nan(f.G);
            relg.mutable_at(i) = optional_or_nan(f.relative_gradient);
            viol.mutable_at(i) = f.max_violation;
          }
          py::dict d;
          d["frame"] = frame;
          d["wall_ms"] = wall;
          d["iterations"] = its;
          d["step_norm"] = step;
          d["grad_norm"] = grad;
          d["G"] = G;
          d["relative_gradient"] = relg;
          d["max_violation"] = viol;
          r["reference_frames"] = d;
          const std::size_t np = c.reference_states.empty() ? 0 : c.reference_states.front().position.size();
          py::array_t<double> p({py::ssize_t(c.reference_states.size()), py::ssize_t(np), py::ssize_t(3)});
          auto w = p.mutable_unchecked<3>();
          for (std::size_t f = 0; f < c.reference_states.size(); ++f)
            for (std::size_t i = 0; i < np; ++i)
              for (int k = 0; k < 3; ++k) w(py::ssize_t(f), py::ssize_t(i), k) = c.reference_states[f].position[i][k];
          r["reference_positions"] = p;
        }
        return r;
      },
      py::arg("scene"), py::arg("solvers"), py::arg("reference"), py::arg("frames"), py::arg("iterations"),
      py::arg("threads"), py::arg("out"), "taut compare (see taut.compare).");

  // The classes are taut's to the user (help(), repr, pickling names): taut.Model, not taut._taut.Model.
  for (const char* name : {"SceneDesc", "ObjectRange", "Model", "Controls", "State", "StepReport", "Solver"})
    m.attr(name).attr("__module__") = "taut";
}
