#pragma once
// Readers and writers: OBJ meshes in, frames and statistics out.
#include <taut/diagnostics.hpp>
#include <taut/types.hpp>

#include <array>
#include <string>
#include <vector>

namespace taut {

struct Model;
struct State;

struct TriangleMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<Index, 3>> triangles;  // polygons are fan-triangulated
  std::vector<int> triangle_line;               // source line of each triangle
};

/// Reads vertices and faces of a Wavefront OBJ file. Errors name `path:line`.
TriangleMesh read_obj(const std::string& path);

/// Writes one frame as OBJ: every object as `o <name>`, every particle as a vertex (particle
/// order), cloth/mesh triangles as `f`, ropes as `l`; 17 significant digits.
void write_obj_frame(const std::string& path, const Model& model, const State& state);

/// Names of the frame formats `RunOptions::formats` and `taut run --format` accept, in the
/// order of docs/formats.md: obj, ply, vtu, pc2.
std::vector<std::string> frame_formats();

/// `DIR/frame_NNNN.<ext>`.
std::string frame_path(const std::string& dir, int frame, const std::string& ext);

struct RunInfo;
/// The statistics JSON of INTERFACE.md.
std::string stats_json(const RunInfo& run);

}  // namespace taut
