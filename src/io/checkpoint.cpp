// Checkpoint files (include/taut/checkpoint.hpp has the layout; docs/reliability.md the use).
#include <taut/checkpoint.hpp>
#include <taut/error.hpp>
#include <taut/io.hpp>
#include <taut/model.hpp>
#include <taut/scene.hpp>

#include "io/frame_writer.hpp"

#include <nlohmann/json.hpp>

#include <bit>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <type_traits>
#include <utility>

namespace taut {

// Every field of these is written below; a new one changes the size and stops the build here
// until it is serialised too and checkpoint_format_version is raised (libstdc++ on x86-64, where
// the sizes are known: std::vector 24 bytes, std::optional<double> 16).
#if defined(__GLIBCXX__) && defined(__x86_64__)
static_assert(sizeof(Controls) == 3 * 24, "a new Controls field: serialise it in checkpoint.cpp");
static_assert(sizeof(SolverMemory) == 24 + 16, "a new SolverMemory field: serialise it in checkpoint.cpp");
static_assert(sizeof(State) == 2 * 24 + 8 + 8 + sizeof(Controls) + sizeof(SolverMemory),
              "a new State field: serialise it in checkpoint.cpp");
static_assert(sizeof(FrameDiagnostics) == 8 + 9 * 8 + 9 * 8 + 8 + 8 + 4 * 8 + 4 + 4 + 8 + 8, "a new FrameDiagnostics field: serialise it in checkpoint.cpp");
#endif

namespace {

constexpr char magic[8] = {'T', 'A', 'U', 'T', 'C', 'K', 'P', 'T'};
constexpr std::size_t header_bytes = 8 + 4 + 8 + 8;

using io_detail::put_le;

void put_vec3s(std::string& out, const std::vector<Vec3>& v) {
  put_le<std::uint64_t>(out, v.size());
  for (const Vec3& x : v)
    for (int k = 0; k < 3; ++k) put_le<double>(out, x[k]);
}

void put_vec3(std::string& out, const Vec3& x) {
  for (int k = 0; k < 3; ++k) put_le<double>(out, x[k]);
}

// Reads the payload front to back; running past its end is a truncated (or forged) file.
class Reader {
 public:
  Reader(std::string_view bytes, const std::string& where) : bytes_(bytes), where_(where) {}

  template <class T>
  T get() {
    static_assert(std::is_arithmetic_v<T>);
    need(sizeof(T), "a number");
    char b[sizeof(T)];
    std::memcpy(b, bytes_.data() + at_, sizeof(T));
    if constexpr (std::endian::native == std::endian::big)
      for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
    at_ += sizeof(T);
    T v;
    std::memcpy(&v, b, sizeof(T));
    return v;
  }

  Vec3 vec3() {
    Vec3 x;
    for (int k = 0; k < 3; ++k) x[k] = get<double>();
    return x;
  }

  std::vector<Vec3> vec3s(const char* what) {
    const std::uint64_t n = get<std::uint64_t>();
    // Checked before allocating: a count the bytes cannot hold is never trusted.
    if (n > (bytes_.size() - at_) / 24) fail(std::string("truncated inside ") + what);
    std::vector<Vec3> v(n);
    for (auto& x : v) x = vec3();
    return v;
  }

  std::size_t left() const { return bytes_.size() - at_; }
  [[noreturn]] void fail(const std::string& what) const { throw InputError(where_, what); }

 private:
  void need(std::size_t n, const char* what) const {
    if (bytes_.size() - at_ < n) fail(std::string("truncated: the checkpoint ends inside ") + what);
  }
  std::string_view bytes_;
  const std::string& where_;
  std::size_t at_ = 0;
};

std::string hex(std::uint64_t v) {
  char buf[19];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

}  // namespace

std::uint64_t fnv1a64(std::string_view bytes, std::uint64_t seed) {
  std::uint64_t h = seed;
  for (const char c : bytes) {
    h ^= std::uint8_t(c);
    h *= 0x100000001b3ull;  // FNV-1a 64 prime (Fowler, Noll, Vo)
  }
  return h;
}

std::uint64_t scene_hash(const SceneDesc& scene, const Model& model) {
  nlohmann::json j = nlohmann::json::parse(scene.resolved_json, nullptr, false);
  if (j.is_object()) j.erase("frames");
  std::uint64_t h = fnv1a64(j.is_discarded() ? scene.resolved_json : j.dump());
  std::string arrays;
  arrays.reserve(model.particle_count() * 32 + 8);
  put_le<std::uint64_t>(arrays, model.particle_count());
  for (std::size_t i = 0; i < model.particle_count(); ++i) {
    put_vec3(arrays, model.rest_position[i]);
    put_le<double>(arrays, model.mass[i]);
  }
  return fnv1a64(arrays, h);
}

std::string checkpoint_path(const std::string& dir) { return dir + "/checkpoint.taut"; }

std::string encode_checkpoint(const Checkpoint& c) {
  const State& s = c.state;
  std::string p;
  p.reserve(256 + 24 * (3 * s.position.size() + s.controls.kinematic_target.size() + s.controls.pin_target.size() +
                        s.controls.external_force.size()) +
            128 * c.frames.size());
  put_le<std::uint64_t>(p, c.scene_hash);
  put_le<std::uint64_t>(p, s.position.size());
  put_le<std::int32_t>(p, s.frame);
  put_le<double>(p, s.time);
  put_vec3s(p, s.position);
  put_vec3s(p, s.velocity);
  put_vec3s(p, s.controls.kinematic_target);
  put_vec3s(p, s.controls.pin_target);
  put_vec3s(p, s.controls.external_force);
  put_vec3s(p, s.memory.previous_velocity);
  put_le<std::uint8_t>(p, s.memory.spectral_radius ? 1 : 0);
  put_le<double>(p, s.memory.spectral_radius.value_or(0.0));
  put_le<double>(p, c.simulate_wall_s);
  put_le<double>(p, c.total_wall_s);
  put_le<std::uint64_t>(p, c.frames.size());
  for (const FrameDiagnostics& f : c.frames) {
    put_le<std::int32_t>(p, f.frame);
    for (double v : {f.time, f.wall_ms, f.kinetic_energy, f.potential_energy, f.elastic_energy, f.max_violation,
                     f.residual, f.constraint_residual, f.mean_edge_strain})
      put_le<double>(p, v);
    put_vec3(p, f.center_of_mass);
    put_vec3(p, f.bbox_min);
    put_vec3(p, f.bbox_max);
    put_le<std::uint64_t>(p, f.contacts);
    put_le<double>(p, f.max_penetration);
    put_le<std::uint64_t>(p, f.vertex_triangle_contacts);
    put_le<std::uint64_t>(p, f.edge_edge_contacts);
    put_le<double>(p, f.collide_ms);
    put_le<std::int64_t>(p, f.crossing_triangles);
    put_le<std::int32_t>(p, f.load_steps);
    put_le<std::int32_t>(p, f.load_halvings);
    put_le<double>(p, f.load_fraction);
    put_le<std::uint32_t>(p, f.warnings);
    put_le<std::int32_t>(p, f.substeps);
  }
  std::string out(magic, sizeof magic);
  put_le<std::uint32_t>(out, checkpoint_format_version);
  put_le<std::uint64_t>(out, p.size());
  put_le<std::uint64_t>(out, fnv1a64(p));
  return out + p;
}

Checkpoint decode_checkpoint(std::string_view bytes, const std::string& where) {
  if (bytes.size() < sizeof magic || std::memcmp(bytes.data(), magic, sizeof magic) != 0)
    throw InputError(where, bytes.size() < sizeof magic && std::string_view(magic, bytes.size()) == bytes
                                ? "truncated: " + std::to_string(bytes.size()) + " bytes, not even a header"
                                : "not a taut checkpoint (no TAUTCKPT magic)");
  if (bytes.size() < header_bytes)
    throw InputError(where, "truncated: " + std::to_string(bytes.size()) + " bytes, the header alone is " +
                                std::to_string(header_bytes));
  Reader h(bytes.substr(sizeof magic, header_bytes - sizeof magic), where);
  const std::uint32_t version = h.get<std::uint32_t>();
  if (version != checkpoint_format_version)
    throw InputError(where, "checkpoint format version " + std::to_string(version) + ", this taut reads version " +
                                std::to_string(checkpoint_format_version) + " (rerun the scene from frame 0)");
  const std::uint64_t size = h.get<std::uint64_t>();
  const std::uint64_t checksum = h.get<std::uint64_t>();
  const std::string_view payload = bytes.substr(header_bytes);
  if (payload.size() < size)
    throw InputError(where, "truncated: the payload is " + std::to_string(payload.size()) + " bytes, the header says " +
                                std::to_string(size));
  if (payload.size() > size)
    throw InputError(where, "corrupt: " + std::to_string(payload.size() - size) + " bytes after the payload");
  if (const std::uint64_t sum = fnv1a64(payload); sum != checksum)
    throw InputError(where, "corrupt: checksum " + hex(sum) + " does not match the stored " + hex(checksum));

  Reader r(payload, where);
  Checkpoint c;
  State& s = c.state;
  c.scene_hash = r.get<std::uint64_t>();
  const std::uint64_t n = r.get<std::uint64_t>();
  s.frame = r.get<std::int32_t>();
  s.time = r.get<double>();
  s.position = r.vec3s("the positions");
  s.velocity = r.vec3s("the velocities");
  s.controls.kinematic_target = r.vec3s("the kinematic targets");
  s.controls.pin_target = r.vec3s("the pin targets");
  s.controls.external_force = r.vec3s("the external forces");
  s.memory.previous_velocity = r.vec3s("the solver memory");
  if (r.get<std::uint8_t>() != 0) s.memory.spectral_radius = r.get<double>();
  else r.get<double>();
  c.simulate_wall_s = r.get<double>();
  c.total_wall_s = r.get<double>();
  const std::uint64_t m = r.get<std::uint64_t>();
  constexpr std::size_t frame_bytes = 4 + 9 * 8 + 9 * 8 + 8 + 8 + 4 * 8 + 4 + 4 + 8 + 4 + 4;
  if (m > r.left() / frame_bytes) r.fail("truncated inside the frame statistics");
  c.frames.resize(m);
  for (FrameDiagnostics& f : c.frames) {
    f.frame = r.get<std::int32_t>();
    for (double* v : {&f.time, &f.wall_ms, &f.kinetic_energy, &f.potential_energy, &f.elastic_energy,
                      &f.max_violation, &f.residual, &f.constraint_residual, &f.mean_edge_strain})
      *v = r.get<double>();
    f.center_of_mass = r.vec3();
    f.bbox_min = r.vec3();
    f.bbox_max = r.vec3();
    f.contacts = std::size_t(r.get<std::uint64_t>());
    f.max_penetration = r.get<double>();
    f.vertex_triangle_contacts = std::size_t(r.get<std::uint64_t>());
    f.edge_edge_contacts = std::size_t(r.get<std::uint64_t>());
    f.collide_ms = r.get<double>();
    f.crossing_triangles = r.get<std::int64_t>();
    f.load_steps = r.get<std::int32_t>();
    f.load_halvings = r.get<std::int32_t>();
    f.load_fraction = r.get<double>();
    f.warnings = r.get<std::uint32_t>();
    f.substeps = r.get<std::int32_t>();
  }
  // The checksum held, so these can only fail for a file written by a broken writer.
  if (r.left() != 0) r.fail("corrupt: " + std::to_string(r.left()) + " bytes after the last field");
  if (s.position.size() != n || s.velocity.size() != n || s.frame < 0 ||
      (!s.controls.external_force.empty() && s.controls.external_force.size() != n) ||
      (!s.memory.previous_velocity.empty() && s.memory.previous_velocity.size() != n))
    r.fail("corrupt: its counts disagree (" + std::to_string(n) + " particles, " + std::to_string(s.position.size()) +
           " positions, " + std::to_string(s.velocity.size()) + " velocities, frame " + std::to_string(s.frame) + ")");
  return c;
}

void write_checkpoint(const std::string& path, const Checkpoint& checkpoint) {
  write_file_atomically(path, encode_checkpoint(checkpoint), /*durable=*/true);
}

Checkpoint read_checkpoint(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "no checkpoint here (write one with taut run SCENE --checkpoint-every K --out DIR)");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw InputError(path, "cannot read the checkpoint");
  return decode_checkpoint(ss.str(), path);
}

void check_checkpoint(const Checkpoint& c, std::uint64_t hash, const Model& model, const std::string& where) {
  if (c.scene_hash != hash)
    throw InputError(where, "written for another scene (scene hash " + hex(c.scene_hash) + ", this scene's " + hex(hash) +
                                "): resume with the same scene file, --set and solver options; only --frames may differ");
  const State& s = c.state;
  if (s.position.size() != model.particle_count() || s.controls.kinematic_target.size() != model.kinematic.size() ||
      s.controls.pin_target.size() != model.pins.size())
    throw InputError(where, "written for " + std::to_string(s.position.size()) + " particles, " +
                                std::to_string(s.controls.kinematic_target.size()) + " kinematic and " +
                                std::to_string(s.controls.pin_target.size()) + " pin targets; this scene has " +
                                std::to_string(model.particle_count()) + ", " + std::to_string(model.kinematic.size()) +
                                " and " + std::to_string(model.pins.size()));
}

}  // namespace taut
