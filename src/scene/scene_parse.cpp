// JSON -> SceneDesc. Every error names the file and the JSON path (INTERFACE.md); unknown keys
// are errors; numbers must be finite and in range.
#include <taut/error.hpp>
#include <taut/scene.hpp>
#include <taut/solver.hpp>

#include "scene/builtin_scenes.hpp"
#include "scene/json_override.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

namespace taut {

namespace {

using nlohmann::json;

const char* type_name(const json& j) {
  switch (j.type()) {
    case json::value_t::null: return "null";
    case json::value_t::boolean: return "a boolean";
    case json::value_t::string: return "a string";
    case json::value_t::array: return "an array";
    case json::value_t::object: return "an object";
    default: return "a number";
  }
}

// Reads one JSON object, remembering which keys were read, so unread keys are reported.
class ObjectReader {
 public:
  ObjectReader(const json& j, std::string file, std::string path)
      : j_(j), file_(std::move(file)), path_(std::move(path)) {
    if (!j_.is_object()) fail("", std::string("expected an object, got ") + type_name(j_));
  }

  std::string child_path(const std::string& key) const {
    return path_.empty() ? key : path_ + "." + key;
  }
  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    const std::string p = key.empty() ? path_ : child_path(key);
    throw InputError(p.empty() ? file_ : file_ + ":" + p, what);
  }
  [[noreturn]] static void fail_at(const std::string& file, const std::string& path,
                                   const std::string& what) {
    throw InputError(path.empty() ? file : file + ":" + path, what);
  }

  bool has(const std::string& key) {
    seen_.insert(key);
    return j_.contains(key);
  }
  const json& at(const std::string& key) {
    seen_.insert(key);
    return j_.at(key);
  }

  Real number(const std::string& key, Real fallback) {
    return has(key) ? number(key) : fallback;
  }
  Real number(const std::string& key) {
    if (!has(key)) fail(key, "missing (required)");
    return as_number(at(key), child_path(key));
  }
  std::optional<Real> optional_number(const std::string& key) {
    if (!has(key)) return std::nullopt;
    return number(key);
  }
  Real as_number(const json& v, const std::string& path) const {
    if (!v.is_number()) fail_at(file_, path, std::string("expected a number, got ") + type_name(v));
    const Real x = v.get<Real>();
    if (!std::isfinite(x)) fail_at(file_, path, "must be finite");
    return x;
  }
  int integer(const std::string& key, int fallback, int lo, int hi) {
    if (!has(key)) return fallback;
    return as_integer(at(key), child_path(key), lo, hi);
  }
  int as_integer(const json& v, const std::string& path, int lo, int hi) const {
    if (!v.is_number_integer() && !(v.is_number_float() && std::isfinite(v.get<double>()) &&
                                    v.get<double>() == std::floor(v.get<double>())))
      fail_at(file_, path, std::string("expected an integer, got ") +
                               (v.is_number() ? "a fraction" : type_name(v)));
    const double x = v.get<double>();
    if (x < lo || x > hi)
      fail_at(file_, path, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return static_cast<int>(x);
  }
  std::string string(const std::string& key, const std::string& fallback) {
    if (!has(key)) return fallback;
    const json& v = at(key);
    if (!v.is_string()) fail(key, std::string("expected a string, got ") + type_name(v));
    return v.get<std::string>();
  }
  bool boolean(const std::string& key, bool fallback) {
    if (!has(key)) return fallback;
    const json& v = at(key);
    if (!v.is_boolean()) fail(key, std::string("expected true or false, got ") + type_name(v));
    return v.get<bool>();
  }
  Vec3 vec3(const std::string& key, const Vec3& fallback) {
    if (!has(key)) return fallback;
    return as_vec3(at(key), child_path(key));
  }
  Vec3 as_vec3(const json& v, const std::string& path) const {
    if (!v.is_array() || v.size() != 3)
      fail_at(file_, path, std::string("expected an array of 3 numbers, got ") +
                               (v.is_array() ? "an array of " + std::to_string(v.size())
                                             : std::string(type_name(v))));
    Vec3 out;
    for (int i = 0; i < 3; ++i) out[i] = as_number(v[i], path + "[" + std::to_string(i) + "]");
    return out;
  }
  // Either one number (all components) or three.
  Vec3 scalar_or_vec3(const std::string& key, const Vec3& fallback) {
    if (!has(key)) return fallback;
    const json& v = at(key);
    if (v.is_number()) return Vec3::Constant(as_number(v, child_path(key)));
    return as_vec3(v, child_path(key));
  }

  // Fails on the first key that was never asked for.
  void finish(const std::string& context) const {
    for (auto it = j_.begin(); it != j_.end(); ++it) {
      if (!seen_.count(it.key()))
        fail(it.key(), "unknown key in " + context);
    }
  }
  const std::string& file() const { return file_; }
  const std::string& path() const { return path_; }

 private:
  const json& j_;
  std::string file_, path_;
  std::set<std::string> seen_;
};

void require(bool ok, ObjectReader& r, const std::string& key, const std::string& what) {
  if (!ok) r.fail(key, what);
}

Real positive(ObjectReader& r, const std::string& key, Real fallback) {
  const Real x = r.number(key, fallback);
  require(x > 0, r, key, "must be positive");
  return x;
}
std::optional<Real> optional_positive(ObjectReader& r, const std::string& key) {
  auto x = r.optional_number(key);
  if (x) require(*x > 0, r, key, "must be positive");
  return x;
}
std::optional<Real> optional_nonnegative(ObjectReader& r, const std::string& key) {
  auto x = r.optional_number(key);
  if (x) require(*x >= 0, r, key, "must be >= 0");
  return x;
}
Real unit_interval(ObjectReader& r, const std::string& key, Real fallback) {
  const Real x = r.number(key, fallback);
  require(x >= 0 && x <= 1, r, key, "must be in [0, 1]");
  return x;
}

MaterialDesc parse_solid_material(const json& j, const std::string& file, const std::string& path) {
  ObjectReader r(j, file, path);
  MaterialDesc m;
  m.density = optional_positive(r, "density");
  m.young = optional_positive(r, "young");
  m.poisson = r.optional_number("poisson");
  if (m.poisson) require(*m.poisson > -1 && *m.poisson < 0.5, r, "poisson", "must be in (-1, 0.5)");
  m.model = r.string("model", m.model);
  if (m.model != "stvk" && m.model != "neo-hookean" && m.model != "corotated")
    r.fail("model", "unknown solid material '" + m.model + "' (expected stvk, neo-hookean or corotated)");
  m.volume_compliance = optional_nonnegative(r, "volume_compliance");
  r.finish("a solid material");
  return m;
}

MaterialDesc parse_material(const json& j, const std::string& file, const std::string& path,
                            ObjectType type) {
  ObjectReader r(j, file, path);
  MaterialDesc m;
  m.density = optional_positive(r, "density");
  m.young = optional_positive(r, "young");
  m.stretch_compliance = optional_nonnegative(r, "stretch_compliance");
  m.pbd_stretch_stiffness = unit_interval(r, "pbd_stretch_stiffness", 1.0);
  if (type == ObjectType::rope) {
    m.radius = optional_positive(r, "radius");
  } else {
    m.poisson = r.optional_number("poisson");
    if (m.poisson) require(*m.poisson > -1 && *m.poisson < 0.5, r, "poisson", "must be in (-1, 0.5)");
    m.thickness = optional_positive(r, "thickness");
    const std::string stretch = r.string("stretch", "springs");
    if (stretch != "springs" && stretch != "membrane")
      r.fail("stretch", "unknown stretch model '" + stretch + "' (expected springs or membrane)");
    m.membrane = stretch == "membrane";
    if (m.membrane && !m.young) r.fail("stretch", "a membrane needs young (and thickness)");
    if (m.membrane && !m.thickness) r.fail("stretch", "a membrane needs thickness");
    if (m.membrane && m.stretch_compliance)
      r.fail("stretch_compliance", "a membrane's compliance comes from young, poisson and thickness; remove it");
    m.bending_stiffness = optional_nonnegative(r, "bending_stiffness");
    m.bend_compliance = optional_nonnegative(r, "bend_compliance");
    if (r.has("pbd_bend_stiffness")) {
      m.pbd_bend_stiffness = unit_interval(r, "pbd_bend_stiffness", 1.0);
    }
  }
  if (m.young && m.stretch_compliance)
    r.fail("stretch_compliance", "give either young or stretch_compliance, not both");
  if (m.bend_compliance && m.bending_stiffness)
    r.fail("bend_compliance", "give either bending_stiffness or bend_compliance, not both");
  r.finish(type == ObjectType::rope ? "a rope material" : "a cloth/mesh material");
  return m;
}

// A rigid scene motion (pins and colliders): keys {time, translate, rotate} with increasing times.
std::vector<PinKey> parse_motion(ObjectReader& r, const std::string& file) {
  std::vector<PinKey> motion;
  if (!r.has("motion")) return motion;
  const json& v = r.at("motion");
  if (!v.is_array() || v.empty())
    r.fail("motion", std::string("expected a non-empty array of keys {time, translate, rotate}, got ") + type_name(v));
  for (std::size_t k = 0; k < v.size(); ++k) {
    ObjectReader key(v[k], file, r.child_path("motion") + "[" + std::to_string(k) + "]");
    PinKey pk;
    pk.time = key.number("time");
    pk.translate = key.vec3("translate", Vec3::Zero());
    pk.rotate = key.vec3("rotate", Vec3::Zero());
    if (!motion.empty() && !(pk.time > motion.back().time))
      key.fail("time", "must be greater than the previous key's time (" + std::to_string(motion.back().time) + " s)");
    key.finish("a motion key");
    motion.push_back(pk);
  }
  return motion;
}

PinDesc parse_pin(const json& j, const std::string& file, const std::string& path) {
  ObjectReader r(j, file, path);
  PinDesc p;
  if (r.has("indices")) {
    const json& v = r.at("indices");
    if (!v.is_array()) r.fail("indices", std::string("expected an array of integers, got ") + type_name(v));
    for (std::size_t i = 0; i < v.size(); ++i)
      p.indices.push_back(r.as_integer(v[i], r.child_path("indices") + "[" + std::to_string(i) + "]",
                                       0, std::numeric_limits<int>::max()));
  }
  if (r.has("box_min") || r.has("box_max")) {
    if (!r.has("box_min")) r.fail("box_min", "missing (box_max given)");
    if (!r.has("box_max")) r.fail("box_max", "missing (box_min given)");
    p.box_min = r.vec3("box_min", Vec3::Zero());
    p.box_max = r.vec3("box_max", Vec3::Zero());
    for (int i = 0; i < 3; ++i)
      require((*p.box_min)[i] <= (*p.box_max)[i], r, "box_max", "must be >= box_min in every coordinate");
  }
  if (p.indices.empty() && !p.box_min) r.fail("", "a pin needs indices or box_min/box_max");
  p.compliance = r.number("compliance", 0.0);
  require(p.compliance >= 0, r, "compliance", "must be >= 0");
  p.offset = r.vec3("offset", Vec3::Zero());
  if (r.has("target")) p.target = r.vec3("target", Vec3::Zero());
  if (p.target && p.offset != Vec3::Zero()) r.fail("target", "give either target or offset, not both");
  p.motion = parse_motion(r, file);
  r.finish("a pin");
  return p;
}

ObjectDesc parse_object(const json& j, const std::string& file, const std::string& path,
                        std::size_t index, const std::string& base_dir) {
  ObjectReader r(j, file, path);
  ObjectDesc o;
  const std::string type = r.string("type", "");
  if (type == "rope") o.type = ObjectType::rope;
  else if (type == "cloth") o.type = ObjectType::cloth;
  else if (type == "mesh") o.type = ObjectType::mesh;
  else if (type == "box") o.type = ObjectType::box;
  else if (type.empty()) r.fail("type", "missing (required): rope, cloth, mesh or box");
  else r.fail("type", "unknown object type '" + type + "' (expected rope, cloth, mesh or box)");
  o.name = r.string("name", type + std::to_string(index));
  require(!o.name.empty() && o.name.find_first_of(" \t\r\n") == std::string::npos, r, "name",
          "must be a non-empty word without spaces");
  o.velocity = r.vec3("velocity", Vec3::Zero());

  constexpr int max_side = 1 << 15;  // 32768^2 particles is far past any machine here
  switch (o.type) {
    case ObjectType::rope:
      o.start = r.vec3("start", Vec3(0, 0, 0));
      o.end = r.vec3("end", Vec3(1, 0, 0));
      require((o.end - o.start).norm() > 0, r, "end", "must differ from start");
      o.segments = r.integer("segments", 10, 1, 1 << 24);
      break;
    case ObjectType::cloth: {
      if (r.has("size")) {
        const json& s = r.at("size");
        const std::string sp = r.child_path("size");
        if (s.is_number()) {
          o.size[0] = o.size[1] = r.as_number(s, sp);
        } else if (s.is_array() && s.size() == 2) {
          for (int i = 0; i < 2; ++i) o.size[i] = r.as_number(s[i], sp + "[" + std::to_string(i) + "]");
        } else {
          r.fail("size", "expected a number or an array of 2 numbers");
        }
        require(o.size[0] > 0 && o.size[1] > 0, r, "size", "must be positive");
      }
      if (r.has("resolution")) {
        const json& s = r.at("resolution");
        const std::string sp = r.child_path("resolution");
        if (s.is_array() && s.size() == 2) {
          for (int i = 0; i < 2; ++i)
            o.resolution[i] = r.as_integer(s[i], sp + "[" + std::to_string(i) + "]", 2, max_side);
        } else if (s.is_number()) {
          o.resolution[0] = o.resolution[1] = r.as_integer(s, sp, 2, max_side);
        } else {
          r.fail("resolution", "expected an integer or an array of 2 integers (particles per side)");
        }
      }
      o.center = r.vec3("center", Vec3::Zero());
      o.normal = r.vec3("normal", Vec3::UnitZ());
      require(o.normal.norm() > 0, r, "normal", "must be a non-zero vector");
      o.normal.normalize();
      break;
    }
    case ObjectType::box: {
      o.box_size = r.vec3("size", Vec3::Ones());
      require(o.box_size.minCoeff() > 0, r, "size", "must be positive in every coordinate");
      if (r.has("cells")) {
        const json& c = r.at("cells");
        const std::string cp = r.child_path("cells");
        if (c.is_array() && c.size() == 3) {
          for (int i = 0; i < 3; ++i) o.cells[i] = r.as_integer(c[i], cp + "[" + std::to_string(i) + "]", 1, 4096);
        } else if (c.is_number()) {
          o.cells[0] = o.cells[1] = o.cells[2] = r.as_integer(c, cp, 1, 4096);
        } else {
          r.fail("cells", "expected an integer or an array of 3 integers (cells per side)");
        }
        if (double(o.cells[0]) * o.cells[1] * o.cells[2] > 2e7) r.fail("cells", "too many cells (more than 2e7)");
      }
      o.center = r.vec3("center", Vec3::Zero());
      break;
    }
    case ObjectType::mesh: {
      const std::string f = r.string("file", "");
      if (f.empty()) r.fail("file", "missing (required): path of an OBJ, Gmsh .msh or TetGen .node/.ele file");
      std::filesystem::path p(f);
      if (p.is_relative() && !base_dir.empty()) p = std::filesystem::path(base_dir) / p;
      o.file = p.lexically_normal().string();
      if (!std::filesystem::is_regular_file(o.file))
        r.fail("file", "no such mesh file '" + o.file + "'");
      o.scale = r.scalar_or_vec3("scale", Vec3::Ones());
      require(o.scale.minCoeff() > 0, r, "scale", "must be positive");
      o.translate = r.vec3("translate", Vec3::Zero());
      o.rotate = r.vec3("rotate", Vec3::Zero());
      const std::string ext = std::filesystem::path(o.file).extension().string();
      o.volumetric = ext == ".msh" || ext == ".node" || ext == ".ele";
      if (r.has("tetrahedralize")) {
        if (o.volumetric) r.fail("tetrahedralize", "only an OBJ surface can be tetrahedralised");
        ObjectReader t(r.at("tetrahedralize"), file, r.child_path("tetrahedralize"));
        o.tetrahedralize_max_edge = t.number("max_edge");
        require(o.tetrahedralize_max_edge > 0, t, "max_edge", "must be positive (target edge length, m)");
        o.tetrahedralize_keep_surface = t.boolean("keep_surface", false);
        t.finish("tetrahedralize");
        o.volumetric = true;
      }
      break;
    }
  }
  const bool solid = o.type == ObjectType::box || (o.type == ObjectType::mesh && o.volumetric);
  if (o.type != ObjectType::rope && !solid) {
    const std::string b = r.string("bending", "dihedral");
    if (b == "dihedral") o.bending = BendingModel::dihedral;
    else if (b == "isometric") o.bending = BendingModel::isometric;
    else if (b == "none") o.bending = BendingModel::none;
    else r.fail("bending", "unknown bending model '" + b + "' (expected dihedral, isometric or none)");
  }
  if (r.has("tethers")) {
    if (solid) r.fail("tethers", "long-range attachments are for cloth, mesh shells and ropes, not solids");
    o.tethers = r.boolean("tethers", false);
  }
  if (r.has("material"))
    o.material = solid ? parse_solid_material(r.at("material"), file, r.child_path("material"))
                       : parse_material(r.at("material"), file, r.child_path("material"), o.type);
  if (r.has("pin")) {
    const json& p = r.at("pin");
    const std::string pp = r.child_path("pin");
    if (p.is_array()) {
      for (std::size_t i = 0; i < p.size(); ++i)
        o.pins.push_back(parse_pin(p[i], file, pp + "[" + std::to_string(i) + "]"));
    } else {
      o.pins.push_back(parse_pin(p, file, pp));
    }
  }
  r.finish("a " + type);
  return o;
}

ColliderDesc parse_collider(const json& j, const std::string& file, const std::string& path,
                            const std::string& base_dir) {
  ObjectReader r(j, file, path);
  ColliderDesc c;
  const std::string type = r.string("type", "");
  if (type == "plane") {
    c.type = ColliderType::plane;
    c.point = r.vec3("point", Vec3::Zero());
    c.normal = r.vec3("normal", Vec3::UnitY());
    require(c.normal.norm() > 0, r, "normal", "must be a non-zero vector");
    c.normal.normalize();
  } else if (type == "sphere") {
    c.type = ColliderType::sphere;
    c.center = r.vec3("center", Vec3::Zero());
    c.radius = positive(r, "radius", 1.0);
  } else if (type == "capsule") {
    // a == b is allowed: a sphere of that radius.
    c.type = ColliderType::capsule;
    if (!r.has("a")) r.fail("a", "missing (required): one end of the capsule's axis, m");
    if (!r.has("b")) r.fail("b", "missing (required): the other end of the capsule's axis, m");
    c.a = r.vec3("a", c.a);
    c.b = r.vec3("b", c.b);
    if (!r.has("radius")) r.fail("radius", "missing (required): the capsule's radius, m");
    c.radius = positive(r, "radius", 1.0);
  } else if (type == "box") {
    c.type = ColliderType::box;
    c.center = r.vec3("center", Vec3::Zero());
    if (!r.has("size")) r.fail("size", "missing (required): the box's edge lengths [sx, sy, sz], m");
    c.size = r.vec3("size", c.size);
    require(c.size.minCoeff() > 0, r, "size", "must be positive in every coordinate");
    c.rotate = r.vec3("rotate", Vec3::Zero());
  } else if (type == "mesh") {
    c.type = ColliderType::mesh;
    auto resolve = [&](const std::string& f) {
      std::filesystem::path p(f);
      if (p.is_relative() && !base_dir.empty()) p = std::filesystem::path(base_dir) / p;
      return p.lexically_normal().string();
    };
    if (r.has("sequence")) {
      // A deforming collider: one OBJ per animation frame, "name_%04d.obj" numbered from
      // `start` on, as far as the files go.
      if (r.has("file")) r.fail("sequence", "give either file or sequence, not both");
      const std::string pattern = r.string("sequence", "");
      const auto pct = pattern.find('%');
      std::size_t end = pct == std::string::npos ? pct : pct + 1;
      while (end != std::string::npos && end < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[end]))) ++end;
      if (pct == std::string::npos || end >= pattern.size() || pattern[end] != 'd' ||
          pattern.find('%', end) != std::string::npos || end - pct > 4)
        r.fail("sequence", "expected a file pattern with one frame number, like \"anim/body_%04d.obj\"");
      const int width = end - pct > 1 ? std::stoi(pattern.substr(pct + 1, end - pct - 1)) : 0;
      const int start = r.integer("start", 0, 0, 100'000'000);
      c.fps = positive(r, "fps", 24.0);
      for (int frame = start;; ++frame) {
        std::string number = std::to_string(frame);
        if (int(number.size()) < width) number.insert(0, std::size_t(width) - number.size(), '0');
        const std::string f = resolve(pattern.substr(0, pct) + number + pattern.substr(end + 1));
        if (!std::filesystem::is_regular_file(f)) {
          if (c.sequence.empty()) r.fail("sequence", "no such mesh file '" + f + "' (the first frame, start " + std::to_string(start) + ")");
          break;
        }
        c.sequence.push_back(f);
      }
      c.file = c.sequence.front();
    } else {
      const std::string f = r.string("file", "");
      if (f.empty()) r.fail("file", "missing (required): path of an OBJ surface (or a sequence of them)");
      c.file = resolve(f);
      if (!std::filesystem::is_regular_file(c.file)) r.fail("file", "no such mesh file '" + c.file + "'");
      if (std::filesystem::path(c.file).extension() != ".obj")
        r.fail("file", "a mesh collider is an OBJ surface (.obj), got '" + c.file + "'");
    }
    c.scale = r.scalar_or_vec3("scale", Vec3::Ones());
    require(c.scale.minCoeff() > 0, r, "scale", "must be positive");
    c.translate = r.vec3("translate", Vec3::Zero());
    c.rotate = r.vec3("rotate", Vec3::Zero());
  } else if (type.empty()) {
    r.fail("type", "missing (required): plane, sphere, capsule, box or mesh");
  } else {
    r.fail("type", "unknown collider type '" + type + "' (expected plane, sphere, capsule, box or mesh)");
  }
  c.motion = parse_motion(r, file);
  c.friction = r.number("friction", 0.0);
  require(c.friction >= 0, r, "friction", "must be >= 0");
  c.static_friction = r.number("static_friction", c.friction);
  require(c.static_friction >= 0, r, "static_friction", "must be >= 0");
  c.margin = r.number("margin", 0.0);
  require(c.margin >= 0, r, "margin", "must be >= 0");
  r.finish("a " + type + " collider");
  return c;
}

CameraDesc parse_camera(const json& j, const std::string& file, const std::string& path) {
  ObjectReader r(j, file, path);
  CameraDesc c;
  if (!r.has("position")) r.fail("position", "missing (required): where the camera is, m");
  if (!r.has("target")) r.fail("target", "missing (required): the point the camera looks at, m");
  c.position = r.vec3("position", c.position);
  c.target = r.vec3("target", c.target);
  require((c.target - c.position).norm() > 0, r, "target", "must differ from camera.position");
  c.fov = r.number("fov", c.fov);
  require(c.fov > 0 && c.fov < 180, r, "fov", "must be in (0, 180) degrees (vertical field of view)");
  r.finish("the camera (position, target, fov)");
  return c;
}

ContactDesc parse_contact(const json& j, const std::string& file, const std::string& path) {
  ObjectReader r(j, file, path);
  ContactDesc c;
  c.self = r.boolean("self", c.self);
  c.objects = r.boolean("objects", c.objects);
  c.thickness = positive(r, "thickness", c.thickness);
  c.friction = r.number("friction", c.friction);
  require(c.friction >= 0, r, "friction", "must be >= 0");
  r.finish("the contact block (self, objects, thickness, friction)");
  return c;
}

SolverDesc parse_solver(const json& j, const std::string& file, const std::string& path) {
  ObjectReader r(j, file, path);
  SolverDesc s;
  s.name = r.string("name", s.name);
  const auto solvers = solver_list();
  if (std::none_of(solvers.begin(), solvers.end(), [&](const SolverInfo& i) { return i.name == s.name; })) {
    std::string names;
    for (const auto& i : solvers) names += (names.empty() ? "" : ", ") + i.name;
    r.fail("name", "unknown solver '" + s.name + "' (expected one of: " + names + ")");
  }
  s.scheme = r.string("scheme", s.scheme);
  const auto schemes = scheme_list();
  if (std::find(schemes.begin(), schemes.end(), s.scheme) == schemes.end()) {
    std::string names;
    for (const auto& n : schemes) names += (names.empty() ? "" : ", ") + n;
    r.fail("scheme", "unknown scheme '" + s.scheme + "' (expected one of: " + names + ")");
  }
  s.iterations = r.integer("iterations", s.iterations, 1, 1 << 20);
  s.substeps = r.integer("substeps", s.substeps, 1, 1 << 20);
  if (r.has("max_substeps")) {
    s.max_substeps = r.integer("max_substeps", s.substeps, 1, 1 << 20);
    require(s.max_substeps >= s.substeps, r, "max_substeps",
            "must be at least substeps (" + std::to_string(s.substeps) + "): the substeps a step may take reach from "
            "substeps to max_substeps");
  }
  if (r.has("substep_motion")) {
    s.substep_motion = r.number("substep_motion", 0.0);
    require(s.substep_motion > 0, r, "substep_motion", "must be > 0 (m: the most a particle may move in one substep)");
  }
  s.relaxation = r.number("relaxation", s.relaxation);
  require(s.relaxation > 0 && s.relaxation <= 2, r, "relaxation", "must be in (0, 2]");
  s.primal_correction = r.boolean("primal_correction", s.primal_correction);
  s.anderson = r.integer("anderson", s.anderson, 0, 16);
  s.tolerance = r.number("tolerance", s.tolerance);
  require(s.tolerance > 0 && s.tolerance < 1, r, "tolerance", "must be in (0, 1) (relative |grad G|)");
  if (r.has("chebyshev")) {
    const json& c = r.at("chebyshev");
    if (c.is_boolean()) {
      s.chebyshev = s.chebyshev_auto = c.get<bool>();
    } else if (c.is_string() && c.get<std::string>() == "auto") {
      s.chebyshev = s.chebyshev_auto = true;
    } else if (c.is_number()) {
      s.chebyshev_rho = r.as_number(c, r.child_path("chebyshev"));
      require(s.chebyshev_rho > 0 && s.chebyshev_rho < 1, r, "chebyshev",
              "the spectral radius must be in (0, 1)");
      s.chebyshev = true;
    } else {
      r.fail("chebyshev", "expected false, true, \"auto\" or a spectral radius in (0, 1)");
    }
  }
  s.chebyshev_delay = r.integer("chebyshev_delay", s.chebyshev_delay, 1, 1000);
  s.initial_guess = r.string("initial_guess", s.initial_guess);
  if (s.initial_guess != "previous" && s.initial_guess != "inertia" && s.initial_guess != "lower-potential" &&
      s.initial_guess != "adaptive")
    r.fail("initial_guess", "unknown initial guess '" + s.initial_guess +
                                "' (expected one of: previous, inertia, lower-potential, adaptive)");
  s.line_search = r.boolean("line_search", s.line_search);
  if (r.has("barrier_distance")) {
    s.barrier_distance = r.number("barrier_distance", 0.0);
    require(s.barrier_distance > 0, r, "barrier_distance", "must be > 0 (m: the contact barrier's reach dhat)");
  }
  if (r.has("barrier_stiffness")) {
    s.barrier_stiffness = r.number("barrier_stiffness", 0.0);
    require(s.barrier_stiffness > 0, r, "barrier_stiffness", "must be > 0 (N/m: the contact barrier's kappa)");
  }
  s.friction_velocity = r.number("friction_velocity", s.friction_velocity);
  require(s.friction_velocity > 0, r, "friction_velocity", "must be > 0 (m/s: the static friction's slip speed eps_v)");
  s.static_solve = r.boolean("static", s.static_solve);
  if (s.static_solve && s.name != "newton")
    r.fail("static", "a static solve (no inertia: the equilibrium of the loads) is newton's; '" + s.name +
                         "' integrates in time (set solver.name to \"newton\" or remove \"static\")");
  r.finish("the solver block");
  return s;
}

// nlohmann reports a byte offset; users want line:column.
std::string line_column(const std::string& text, std::size_t byte) {
  std::size_t line = 1, col = 1;
  for (std::size_t i = 0; i < std::min(byte, text.size()); ++i) {
    if (text[i] == '\n') { ++line; col = 1; } else { ++col; }
  }
  return std::to_string(line) + ":" + std::to_string(col);
}

// Scene text -> JSON, with taut's own error messages (line:column for syntax errors).
json parse_scene_json(const std::string& text, const std::string& where) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    std::string what = e.what();
    // "[json.exception.parse_error.101] parse error at line 1, column 14: syntax error ..."
    if (auto p = what.find("syntax error"); p != std::string::npos) what = what.substr(p);
    throw InputError(where + ":" + line_column(text, e.byte == 0 ? 0 : e.byte - 1),
                     "invalid JSON: " + what);
  } catch (const json::exception& e) {
    // e.g. out_of_range.406 "number overflow parsing '1e999'"
    std::string what = e.what();
    if (auto p = what.find("] "); p != std::string::npos) what = what.substr(p + 2);
    throw InputError(where, "invalid JSON: " + what + " (numbers must be finite doubles)");
  }
}

}  // namespace

SceneDesc parse_scene(const std::string& text, const std::string& where,
                      const std::string& base_dir, const std::vector<std::string>& overrides) {
  json j = parse_scene_json(text, where);
  // The root must be an object before overrides can edit it.
  if (!j.is_object()) ObjectReader r0(j, where, "");
  for (const auto& o : overrides) apply_override(j, o);

  ObjectReader r(j, where, "");
  SceneDesc s;
  s.source = where;
  s.resolved_json = j.dump();
  s.name = r.string("name", std::filesystem::path(where).stem().string());
  // The name becomes the default output folder out/<name>/.
  require(!s.name.empty() && s.name.find_first_of("/\\ \t\r\n") == std::string::npos && s.name != "." &&
              s.name != "..",
          r, "name", "must be a non-empty word without slashes or spaces");
  r.string("description", "");  // free text shown by `taut scenes`
  s.dt = positive(r, "dt", s.dt);
  s.frames = r.integer("frames", s.frames, 0, 10'000'000);
  s.gravity = r.vec3("gravity", s.gravity);
  s.damping = r.number("damping", 0.0);
  require(s.damping >= 0, r, "damping", "must be >= 0");
  if (r.has("solver")) s.solver = parse_solver(r.at("solver"), where, "solver");
  if (!r.has("objects")) r.fail("objects", "missing (required): the list of bodies to simulate");
  const json& objects = r.at("objects");
  if (!objects.is_array() || objects.empty())
    r.fail("objects", "expected a non-empty array of objects");
  std::set<std::string> names;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const std::string p = "objects[" + std::to_string(i) + "]";
    s.objects.push_back(parse_object(objects[i], where, p, i, base_dir));
    if (!names.insert(s.objects.back().name).second)
      ObjectReader::fail_at(where, p + ".name", "duplicate object name '" + s.objects.back().name + "'");
  }
  if (r.has("colliders")) {
    const json& colliders = r.at("colliders");
    if (!colliders.is_array()) r.fail("colliders", "expected an array of colliders");
    for (std::size_t i = 0; i < colliders.size(); ++i)
      s.colliders.push_back(parse_collider(colliders[i], where, "colliders[" + std::to_string(i) + "]", base_dir));
  }
  if (r.has("camera")) s.camera = parse_camera(r.at("camera"), where, "camera");
  if (r.has("contact")) s.contact = parse_contact(r.at("contact"), where, "contact");
  if (s.solver.max_substeps > s.solver.substeps && s.solver.substep_motion == 0 && !s.contact)
    ObjectReader::fail_at(where, "solver.substep_motion",
                          "required with max_substeps where the scene has no `contact` block (m: the most a particle "
                          "may move in one substep; with `contact` it defaults to the contact thickness)");
  r.finish("the scene");
  return s;
}

std::string override_scene_json(const std::string& text, const std::string& where,
                                const std::vector<std::string>& overrides) {
  json j = parse_scene_json(text, where);
  if (!j.is_object()) ObjectReader r0(j, where, "");
  for (const auto& o : overrides) apply_override(j, o);
  return j.dump();
}

SceneSource read_scene_source(const std::string& file_or_name) {
  // Built-in scenes resolve their mesh files against the scenes/ folder they came from.
  for (const auto& b : builtin_scenes()) {
    if (file_or_name == b.name) return {b.json, "builtin:" + file_or_name, TAUT_SCENE_DIR};
  }
  std::ifstream in(file_or_name, std::ios::binary);
  if (!in) {
    std::string names;
    for (const auto& b : builtin_scenes()) names += (names.empty() ? "" : ", ") + std::string(b.name);
    throw InputError(file_or_name, std::filesystem::exists(file_or_name)
                                       ? "cannot read the file"
                                       : "no such file or built-in scene (built-in: " + names + ")");
  }
  if (std::filesystem::is_directory(file_or_name)) throw InputError(file_or_name, "is a directory, not a scene file");
  std::stringstream ss;
  ss << in.rdbuf();
  return {ss.str(), file_or_name, std::filesystem::path(file_or_name).parent_path().string()};
}

SceneDesc load_scene(const std::string& file_or_name, const std::vector<std::string>& overrides) {
  const SceneSource source = read_scene_source(file_or_name);
  return parse_scene(source.text, source.where, source.base_dir, overrides);
}

std::vector<BuiltinSceneInfo> list_builtin_scenes() {
  std::vector<BuiltinSceneInfo> out;
  for (const auto& b : builtin_scenes()) {
    std::string description;
    const json j = json::parse(b.json, nullptr, false);
    if (j.is_object() && j.contains("description") && j["description"].is_string())
      description = j["description"].get<std::string>();
    out.push_back({b.name, description});
  }
  return out;
}

}  // namespace taut
