#pragma once
// Checkpoints: a run's State and the statistics gathered so far, in one binary file, so that
// `taut run SCENE --resume DIR` continues bit for bit where the run stopped
// (docs/reliability.md, "Checkpoint and resume"). In taut::io.
//
// File layout (all integers and reals little-endian; reals IEEE-754 binary64):
//
//   header (28 bytes)
//     char[8]   magic "TAUTCKPT"
//     u32       format version (checkpoint_format_version)
//     u64       payload bytes
//     u64       FNV-1a 64 of the payload bytes
//   payload
//     u64       scene hash (scene_hash)
//     u64       particles n
//     i32       frame;  f64 time
//     vec3s     position (n), velocity (n)
//     vec3s     controls: kinematic_target, pin_target, external_force (0 or n)
//     vec3s     memory: previous_velocity (0 or n)
//     u8, f64   memory: spectral_radius present (0/1), its value
//     f64       simulate_wall_s, total_wall_s so far
//     u64       m, then m FrameDiagnostics (run_simulation: frames 1..frame): i32 frame, f64 time, wall_ms,
//               kinetic, potential, elastic energy, max_violation, residual, constraint_residual,
//               mean_edge_strain, center_of_mass (3), bbox_min (3), bbox_max (3), u64 contacts,
//               f64 max_penetration, u64 vertex_triangle, edge_edge contacts, f64 collide_ms,
//               i64 crossing_triangles, i32 load_steps, load_halvings, f64 load_fraction,
//               u32 warnings, i32 substeps
//   where vec3s = u64 count, then count x 3 f64.
//
// Every field of State, Controls, SolverMemory and FrameDiagnostics is in it: a field added to
// one of them must be added here and the version raised (checkpoint.cpp checks the sizes).
#include <taut/diagnostics.hpp>
#include <taut/state.hpp>

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace taut {

struct Model;
struct SceneDesc;

inline constexpr std::uint32_t checkpoint_format_version = 6;

struct Checkpoint {
  std::uint64_t scene_hash = 0;
  State state;                           // at the end of frame state.frame
  std::vector<FrameDiagnostics> frames;  // the stats of frames 1..state.frame
  double simulate_wall_s = 0.0;          // wall-clock totals up to the checkpoint
  double total_wall_s = 0.0;
};

/// FNV-1a 64 of a byte string (the checkpoint's checksum and the scene hash).
std::uint64_t fnv1a64(std::string_view bytes, std::uint64_t seed = 0xcbf29ce484222325ull);

/// What a checkpoint belongs to: FNV-1a 64 of the scene's resolved JSON (SceneDesc::
/// resolved_json: the file after every override, which the CLI's --dt, --solver, --scheme,
/// --substeps and --iterations are) without its "frames" (how far to run is not what is run),
/// then of the model's rest positions and masses (a mesh file that changed is another scene).
std::uint64_t scene_hash(const SceneDesc& scene, const Model& model);

/// `dir + "/checkpoint.taut"`.
std::string checkpoint_path(const std::string& dir);

/// The file's bytes.
std::string encode_checkpoint(const Checkpoint& checkpoint);

/// The inverse of encode_checkpoint. Throws InputError at `where` (the file) when the bytes are
/// not a checkpoint, are of another format version, are truncated or fail the checksum.
Checkpoint decode_checkpoint(std::string_view bytes, const std::string& where);

/// encode_checkpoint, written to `path.tmp`, fsynced and renamed onto `path` (atomic replace).
void write_checkpoint(const std::string& path, const Checkpoint& checkpoint);

/// Reads and decodes `path`; a missing or unreadable file is an InputError too.
Checkpoint read_checkpoint(const std::string& path);

/// Throws InputError at `where` unless the checkpoint was written for this scene (`hash`) and
/// fits the model (particle, kinematic and pin counts).
void check_checkpoint(const Checkpoint& checkpoint, std::uint64_t hash, const Model& model, const std::string& where);

}  // namespace taut
