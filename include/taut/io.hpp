#pragma once
// Readers and writers: OBJ meshes in, frames and statistics out.
#include <taut/diagnostics.hpp>
#include <taut/types.hpp>

#include <array>
#include <string>
#include <string_view>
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

/// A tetrahedral mesh (docs/meshes.md). `vertices`: #V positions; `tets`: #T by 4 vertex
/// indices, positively oriented: (x1-x0)·((x2-x0)×(x3-x0)) > 0.
struct TetMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<Index, 4>> tets;
};

/// Reads a TetGen `.node`/`.ele` pair; given either file, finds the other (same stem).
/// Numbering starts at 0 or 1 as the first node says; `#` comments, attributes and boundary
/// markers are allowed; 10-node tets contribute their 4 corners. Only vertices some tet uses are
/// kept, in file order. Errors (InputError) name `file:line` and elements by their number in the
/// file: bad counts, truncation, non-finite coordinates, out-of-range nodes, degenerate
/// (zero-volume) and inverted (negative-volume) tets.
TetMesh read_tetgen(const std::string& node_or_ele_path);

/// Reads a Gmsh ASCII `.msh` file, format 2.2 or 4.1: 4-node (and 10-node, corners only)
/// tetrahedra; points, lines and surface elements are ignored; node tags are mapped to indices.
/// Binary files, other versions and other volume elements are errors. Checks as read_tetgen.
TetMesh read_gmsh(const std::string& msh_path);

/// read_gmsh for `.msh`, read_tetgen for `.node` and `.ele`; any other extension is an error.
TetMesh read_tet_mesh(const std::string& path);

/// Writes Gmsh ASCII 4.1 (one volume entity, node and element tags from 1), 17 significant
/// digits; written to `path.tmp` and renamed.
void write_gmsh(const std::string& path, const TetMesh& mesh);

/// Writes `<stem>.node` and `<stem>.ele` (numbered from 1) for a path ending in .node or .ele.
void write_tetgen(const std::string& node_or_ele_path, const TetMesh& mesh);

/// Tetrahedralises the volume a closed triangle surface encloses, with Gmsh (libgmsh): the
/// surface is remeshed and the volume filled with tets whose edges are at most about `max_edge`
/// (the same units as the vertices; median edge ~0.65 max_edge). The surface must be closed (every
/// edge in exactly two triangles), consistently oriented and without self-intersections.
/// Errors are InputError at `where` (the OBJ path; `where:line` when a triangle is to blame,
/// using `surface.triangle_line`), naming the edge or triangles (OBJ vertex numbers, from 1).
/// The result is positively oriented and holds only vertices that tets use. With `keep_surface`
/// the surface is not remeshed: its own triangles bound the tets (a simulated surface that is
/// the render mesh, vertex for vertex), and the interior's tets are graded from their sizes
/// (Gmsh's Delaunay refinement: `max_edge` does not refine a coarse surface). Where Gmsh cannot
/// remesh a surface (it cannot parametrise a patch, or the remeshed patches overlap), the
/// surface is kept so, and the error, if that fails too, names both attempts.
TetMesh tetrahedralize(const TriangleMesh& surface, double max_edge, const std::string& where, bool keep_surface = false);

/// Writes one frame as OBJ: every object as `o <name>`, every particle as a vertex (particle
/// order), cloth/mesh triangles and solids' surface triangles as `f`, ropes as one `l a b` per
/// segment (which every common reader loads whole); numbers in the shortest form that
/// round-trips exactly (std::to_chars), so a frame is the state itself.
void write_obj_frame(const std::string& path, const Model& model, const State& state);

/// One OBJ frame read back, the inverse of write_obj_frame (taut render reads these): `o` starts
/// an object, `v` adds a vertex to it, `f` (fan-triangulated) and `l` records (global, 0-based
/// indices after reading) belong to the object they follow; an `l` starting at the vertex where
/// the object's previous `l` ended extends that polyline, so a rope written segment by segment
/// reads back as one polyline. Errors (InputError) name `path:line`.
struct ObjFrame {
  struct Object {
    std::string name;
    Index first_vertex = 0, vertex_count = 0;
    std::vector<std::array<Index, 3>> triangles;
    std::vector<std::vector<Index>> polylines;
  };
  std::vector<Vec3> vertices;
  std::vector<Object> objects;
};
ObjFrame read_obj_frame(const std::string& path);

/// Names of the frame formats `RunOptions::formats` and `taut run --format` accept, in the
/// order of docs/formats.md: obj, ply, vtu, pc2.
std::vector<std::string> frame_formats();

/// `DIR/frame_NNNN.<ext>`.
std::string frame_path(const std::string& dir, int frame, const std::string& ext);

struct RunInfo;
/// The statistics JSON of INTERFACE.md.
std::string stats_json(const RunInfo& run);

/// Writes `bytes` to `path + ".tmp"` in the same directory and renames it onto `path`, so
/// `path` is never half-written: a reader sees the old file or the new one. `durable`: fsync
/// the file before the rename and the directory after it (checkpoints), so the new file also
/// survives a power cut. On failure the temporary is removed and an InputError names `path`.
void write_file_atomically(const std::string& path, std::string_view bytes, bool durable = false);

}  // namespace taut
