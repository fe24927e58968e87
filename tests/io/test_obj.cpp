// OBJ frames are the state: positions round-trip exactly through the writer and reader. OBJ
// shells: the seams of unwelded exports are joined.
#include "model/mesh_topology.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

using namespace taut;

namespace {

// The sheet the shell tests load: n x n quads (two triangles each) of 0.1 m in the y = 0 plane,
// vertex v at (0.1 (v mod (n + 1)), 0, 0.1 (v div (n + 1))).
std::vector<std::array<int, 3>> sheet_faces(int n) {
  auto id = [&](int i, int j) { return j * (n + 1) + i; };
  std::vector<std::array<int, 3>> faces;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      faces.push_back({id(i, j), id(i, j + 1), id(i + 1, j + 1)});
      faces.push_back({id(i, j), id(i + 1, j + 1), id(i + 1, j)});
    }
  return faces;
}

Vec3 sheet_vertex(int n, int v) { return Vec3(0.1 * (v % (n + 1)), 0, 0.1 * (v / (n + 1))); }

}  // namespace

TEST(ObjFrames, PositionsRoundTripBitForBit) {
  const SceneDesc scene = test::scene_from_json(R"({"dt": 0.01, "frames": 3,
      "objects": [{"name": "c", "type": "cloth", "resolution": [4, 4], "material": {"young": 1e5, "thickness": 0.001}}]})");
  const Model model = build_model(scene);
  auto solver = make_solver(scene.solver, model);
  State state = initial_state(model);
  StepOptions options;
  options.dt = scene.dt;
  solver->step(model, state, options);  // non-round numbers
  const std::string dir = (std::filesystem::temp_directory_path() / "taut_obj_roundtrip").string();
  std::filesystem::create_directories(dir);
  const std::string path = frame_path(dir, 1, "obj");
  write_obj_frame(path, model, state);
  const TriangleMesh back = read_obj(path);
  ASSERT_EQ(back.vertices.size(), state.position.size());
  EXPECT_EQ(std::memcmp(back.vertices.data(), state.position.data(), state.position.size() * sizeof(Vec3)), 0);
  EXPECT_EQ(back.triangles.size(), model.objects[0].triangles.size());
  std::filesystem::remove_all(dir);
}

// read_obj_frame is write_obj_frame's inverse: objects, positions (bit for bit), triangles and the
// rope's polyline come back; taut render reads frames this way.
TEST(ObjFrames, ReadObjFrameRecoversObjectsAndTopology) {
  const SceneDesc scene = test::scene_from_json(R"({"dt": 0.01, "frames": 1, "objects": [
      {"name": "c", "type": "cloth", "resolution": [3, 2], "material": {"young": 1e5, "thickness": 0.001}},
      {"name": "r", "type": "rope", "segments": 4, "start": [0, 1, 0.1], "end": [0.3, 1.2, 0.7], "material": {"density": 0.1}}]})");
  const Model model = build_model(scene);
  State state = initial_state(model);
  state.position[3] += Vec3(1.0 / 3, 1e-17, -2.0 / 7);
  const std::string dir = (std::filesystem::temp_directory_path() / "taut_obj_frame_read").string();
  std::filesystem::create_directories(dir);
  const std::string path = frame_path(dir, 0, "obj");
  write_obj_frame(path, model, state);
  const ObjFrame back = read_obj_frame(path);
  ASSERT_EQ(back.vertices.size(), state.position.size());
  EXPECT_EQ(std::memcmp(back.vertices.data(), state.position.data(), state.position.size() * sizeof(Vec3)), 0);
  ASSERT_EQ(back.objects.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back.objects[i].name, model.objects[i].name);
    EXPECT_EQ(back.objects[i].first_vertex, model.objects[i].first_particle);
    EXPECT_EQ(back.objects[i].vertex_count, model.objects[i].particle_count);
    EXPECT_EQ(back.objects[i].triangles, model.objects[i].triangles);
  }
  ASSERT_EQ(back.objects[1].polylines.size(), 1u);
  EXPECT_EQ(back.objects[1].polylines[0], model.objects[1].polyline);
  EXPECT_TRUE(back.objects[0].polylines.empty());
  // On disk the rope is one two-vertex `l` per segment (what Blender's importer reads whole).
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);)
    if (line.rfind("l ", 0) == 0) lines.push_back(line);
  const auto& rope = model.objects[1].polyline;
  ASSERT_EQ(lines.size(), rope.size() - 1);
  for (std::size_t s = 0; s + 1 < rope.size(); ++s)
    EXPECT_EQ(lines[s], "l " + std::to_string(rope[s] + 1) + " " + std::to_string(rope[s + 1] + 1));
  std::filesystem::remove_all(dir);
}

// `l` records that continue one another join into one polyline; a gap starts a new one; a long
// `l` is read whole.
TEST(ObjFrames, ReadObjFrameJoinsChainedLines) {
  const std::string dir = (std::filesystem::temp_directory_path() / "taut_obj_frame_lines").string();
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/lines.obj";
  std::ofstream(path) << "o a\nv 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nv 4 0 0\n"
                         "l 1 2\nl 2 3\nl 4 5\no b\nv 0 1 0\nv 1 1 0\nv 2 1 0\nl 6 7 8\n";
  const ObjFrame back = read_obj_frame(path);
  ASSERT_EQ(back.objects.size(), 2u);
  EXPECT_EQ(back.objects[0].polylines, (std::vector<std::vector<Index>>{{0, 1, 2}, {3, 4}}));
  EXPECT_EQ(back.objects[1].polylines, (std::vector<std::vector<Index>>{{5, 6, 7}}));
  std::filesystem::remove_all(dir);
}

// What other exporters write: CRLF endings, tabs, `vt`/`vn` and the `i/t/n` forms, negative
// indices, vertex colours after the coordinates, a leading '+', trailing comments, a face
// continued over two lines with a backslash, and records that carry nothing (o, g, s, usemtl,
// mtllib, l). read_obj keeps the vertices and faces, and a face's line is its first line.
TEST(ObjFrames, ReadObjTakesWhatExportersWrite) {
  const std::string dir = (std::filesystem::temp_directory_path() / "taut_obj_exporters").string();
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/m.obj";
  {
    std::ofstream f(path, std::ios::binary);
    f << "# exported\r\nmtllib m.mtl\r\no Sheet\r\n"
         "v -1 0 -1 0.8 0.2 0.2\r\n"       // line 4: a colour
         "v\t+1\t0\t-1  # corner\r\n"       // line 5: tabs, '+', a comment
         "v 1 0 1\r\nv -1.0e0 0 1\r\n"      // lines 6, 7
         "vt 0 0\r\nvn 0 1 0\r\ng part\r\nusemtl cloth\r\ns off\r\n"  // lines 8-12
         "f 1/1/1 -2/1/1 \\\r\n  2/1/1 # the first face\r\n"  // lines 13-14: negative index, continued
         "f 1//1 4//1 3//1\r\n"              // line 15
         "l 1 2\r\n";
  }
  const TriangleMesh m = read_obj(path);
  ASSERT_EQ(m.vertices.size(), 4u);
  EXPECT_EQ(m.vertices[0], Vec3(-1, 0, -1));
  EXPECT_EQ(m.vertices[1], Vec3(1, 0, -1));
  EXPECT_EQ(m.vertices[3], Vec3(-1, 0, 1));
  ASSERT_EQ(m.triangles.size(), 2u);
  EXPECT_EQ(m.triangles[0], (std::array<Index, 3>{0, 2, 1}));
  EXPECT_EQ(m.triangles[1], (std::array<Index, 3>{0, 3, 2}));
  EXPECT_EQ(m.triangle_line, (std::vector<int>{13, 15}));
  // A UTF-8 byte-order mark before the first record (Windows tools); a triangle written as a
  // quad with its last corner twice, and one with a corner twice at the start and the end of
  // the list (one corner each); a face with two corners left (dropped: no surface).
  {
    std::ofstream f(path, std::ios::binary);
    f << "\xEF\xBB\xBFv 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nv 1 1 0\r\n"
         "f 1 2 3 3\r\nf 2 2 4 3 2\r\nf 1 2 2\r\nf 3 4 1\r\n";
  }
  const TriangleMesh q = read_obj(path);
  ASSERT_EQ(q.vertices.size(), 4u);
  EXPECT_EQ(q.vertices[0], Vec3(0, 0, 0));
  EXPECT_EQ(q.triangles, (std::vector<std::array<Index, 3>>{{0, 1, 2}, {1, 3, 2}, {2, 3, 0}}));
  EXPECT_EQ(q.triangle_line, (std::vector<int>{5, 6, 8}));
  // An error after a continued record names the right line.
  {
    std::ofstream f(path, std::ios::binary);
    f << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 \\\n 2 3\nf 1 2 9\n";
  }
  try {
    read_obj(path);
    ADD_FAILURE() << "no error for an index out of range";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("m.obj:6"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

// The seams of an unwelded export (seam_joins): each open edge lying corner on corner on exactly
// one other is joined with it; a point where pieces touch, three open edges on one line, copies
// lying on each other and an edge that moves apart in a later file are not.
TEST(ObjShells, SeamJoinsJoinOnlyTwoOpenEdgesThatCoincide) {
  using Tris = std::vector<std::array<Index, 3>>;
  auto joins = [](const Tris& t, const std::vector<Vec3>& x) { return seam_joins(t, {&x}); };
  auto identity = [](std::size_t n) {
    std::vector<Index> to(n);
    for (std::size_t v = 0; v < n; ++v) to[v] = Index(v);
    return to;
  };
  // Two triangles of a square, each with its own corners: the diagonal's copies join.
  const std::vector<Vec3> square = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  EXPECT_EQ(joins({{0, 1, 2}, {3, 4, 5}}, square), (std::vector<Index>{0, 1, 2, 0, 2, 5}));
  // Oriented alike (one face flipped): joined all the same, corner on corner.
  EXPECT_EQ(joins({{0, 1, 2}, {3, 5, 4}}, square), (std::vector<Index>{0, 1, 2, 0, 2, 5}));
  // Touching at a point only: left apart.
  const std::vector<Vec3> bow = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 0}, {-1, 0, 0}, {0, -1, 0}};
  EXPECT_EQ(joins({{0, 1, 2}, {3, 4, 5}}, bow), identity(6));
  // Three pages on one spine, each with its own copy of it: no edge with three triangles.
  const std::vector<Vec3> book = {{0, 0, 0}, {0, 1, 0}, {1, 0, 0}, {0, 0, 0}, {0, 1, 0}, {0, 0, 1},
                                  {0, 0, 0}, {0, 1, 0}, {-1, 0, 0}};
  EXPECT_EQ(joins({{0, 1, 2}, {3, 4, 5}, {6, 7, 8}}, book), identity(9));
  // A triangle and its copy on it: not one face twice.
  const std::vector<Vec3> twice = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  EXPECT_EQ(joins({{0, 1, 2}, {3, 4, 5}}, twice), identity(6));
  // A closed surface as read is kept.
  const std::vector<Vec3> tet = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  EXPECT_EQ(joins({{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}}, tet), identity(4));
  // A sequence: joined only where the copies coincide in every file.
  std::vector<Vec3> later = square;
  for (Vec3& p : later) p += Vec3(0, 0, 2);
  EXPECT_EQ(seam_joins({{0, 1, 2}, {3, 4, 5}}, {&square, &later}), (std::vector<Index>{0, 1, 2, 0, 2, 5}));
  later[4] += Vec3(0, 0, 0.1);
  EXPECT_EQ(seam_joins({{0, 1, 2}, {3, 4, 5}}, {&square, &later}), identity(6));
}

// A `mesh` object from a file that gives every face its own corners is the same cloth as the
// welded file (particles in the order of their first corner, the same edges and hinges, the same
// frames bit for bit); before, it fell apart into separate triangles.
TEST(ObjShells, AnUnweldedSheetIsTheWeldedCloth) {
  const std::string dir = (std::filesystem::temp_directory_path() / "taut_obj_unwelded").string();
  std::filesystem::create_directories(dir);
  const int n = 3;
  const std::vector<std::array<int, 3>> faces = sheet_faces(n);
  auto at = [&](int v) { return sheet_vertex(n, v); };
  // The welded file lists the vertices in the order the unwelded one first uses them.
  std::vector<int> order, slot((n + 1) * (n + 1), -1);
  for (const auto& f : faces)
    for (int v : f)
      if (slot[std::size_t(v)] < 0) {
        slot[std::size_t(v)] = int(order.size());
        order.push_back(v);
      }
  {
    std::ofstream f(dir + "/welded.obj");
    f.precision(17);
    for (int v : order) f << "v " << at(v)[0] << " " << at(v)[1] << " " << at(v)[2] << "\n";
    for (const auto& t : faces) f << "f " << slot[std::size_t(t[0])] + 1 << " " << slot[std::size_t(t[1])] + 1 << " " << slot[std::size_t(t[2])] + 1 << "\n";
  }
  {
    std::ofstream f(dir + "/unwelded.obj");
    f.precision(17);
    for (const auto& t : faces)
      for (int v : t) f << "v " << at(v)[0] << " " << at(v)[1] << " " << at(v)[2] << "\n";
    for (std::size_t q = 0; q < faces.size(); ++q) f << "f " << 3 * q + 1 << " " << 3 * q + 2 << " " << 3 * q + 3 << "\n";
  }
  auto scene = [&](const std::string& file) {
    return parse_scene(R"({"name": "s", "dt": 0.01, "frames": 5, "gravity": [0, -9.81, 0],
      "solver": {"name": "xpbd", "iterations": 5, "substeps": 2},
      "objects": [{"name": "m", "type": "mesh", "file": ")" + file + R"(", "translate": [0, 1, 0],
        "pin": {"box_min": [-0.01, 0.9, -0.01], "box_max": [0.01, 1.1, 0.31]},
        "material": {"density": 0.2, "young": 1e5, "poisson": 0.3, "thickness": 0.001}}]})",
                       "s.json", dir);
  };
  const Model welded = build_model(scene("welded.obj")), unwelded = build_model(scene("unwelded.obj"));
  ASSERT_EQ(unwelded.particle_count(), std::size_t((n + 1) * (n + 1)));
  EXPECT_EQ(unwelded.rest_position, welded.rest_position);
  EXPECT_EQ(unwelded.objects[0].triangles, welded.objects[0].triangles);
  const State a = test::simulate(scene("welded.obj")), b = test::simulate(scene("unwelded.obj"));
  ASSERT_EQ(a.position.size(), b.position.size());
  EXPECT_EQ(std::memcmp(a.position.data(), b.position.data(), a.position.size() * sizeof(Vec3)), 0);
  // It hangs as a sheet: the free edge sags but stays within the cloth's reach of the pins.
  Real lowest = 1;
  for (const Vec3& x : b.position) lowest = std::min(lowest, x.y());
  EXPECT_LT(lowest, 1 - 1e-3);
  EXPECT_GT(lowest, 1 - 0.3 * 1.01);
  std::filesystem::remove_all(dir);
}

// without_zero_area on small cases: what each kind of zero-area face becomes, and what is left.
TEST(ObjShells, ZeroAreaFacesAreCollapsedSplitOrDropped) {
  using Tris = std::vector<std::array<Index, 3>>;
  auto sorted = [](Tris t) {
    for (auto& f : t) std::rotate(f.begin(), std::min_element(f.begin(), f.end()), f.end());
    std::sort(t.begin(), t.end());
    return t;
  };
  // A square (0, 1, 2, 3) with corner 4 halfway along its diagonal (0, 2): the face (0, 2, 3)
  // split there, and the cap (0, 2, 4). The cap goes; the face across, (0, 1, 2), is split at 4.
  const std::vector<Vec3> square = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.5, 0.5, 0}};
  ZeroAreaRepair r = without_zero_area({{0, 1, 2}, {0, 4, 3}, {4, 2, 3}, {2, 0, 4}}, {&square});
  EXPECT_EQ(r.unrepaired, -1) << r.why;
  EXPECT_EQ(r.split, 1);
  EXPECT_EQ(sorted(r.triangles), sorted({{0, 1, 4}, {4, 1, 2}, {0, 4, 3}, {4, 2, 3}}));
  EXPECT_EQ(r.source.size(), r.triangles.size());
  // The same cap on the open side of the sheet: no face across, so it is dropped.
  r = without_zero_area({{0, 4, 3}, {4, 2, 3}, {2, 0, 4}}, {&square});
  EXPECT_EQ(r.dropped, 1);
  EXPECT_EQ(sorted(r.triangles), sorted({{0, 4, 3}, {4, 2, 3}}));
  // A needle: corner 5 on corner 2, the face (2, 3, 0) given it, closed by (2, 5, 0): collapsed
  // into the lower-numbered corner, 2.
  const std::vector<Vec3> needle = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.5, 0.5, 0}, {1, 1, 0}};
  r = without_zero_area({{0, 1, 2}, {5, 3, 0}, {2, 5, 0}}, {&needle});
  EXPECT_EQ(r.collapsed, 1);
  EXPECT_EQ(r.to[5], 2);
  EXPECT_EQ(sorted(r.triangles), sorted({{0, 1, 2}, {2, 3, 0}}));
  // Two corners 1e-13 apart are one point (and the face has zero area); 1e-3 apart, on the
  // diagonal, they are not, and the face is a cap: the face across its long edge is split.
  std::vector<Vec3> near = needle;
  near[5] += Vec3(1e-13, -1e-13, 0);
  EXPECT_EQ(without_zero_area({{0, 1, 2}, {5, 3, 0}, {2, 5, 0}}, {&near}).collapsed, 1);
  near[5] = Vec3(1 - 1e-3, 1 - 1e-3, 0);
  r = without_zero_area({{0, 1, 2}, {5, 3, 0}, {2, 5, 0}}, {&near});
  EXPECT_EQ(r.split, 1);
  EXPECT_EQ(sorted(r.triangles), sorted({{5, 3, 0}, {2, 5, 1}, {5, 0, 1}}));
  // A face with a repeated corner (what joining a needle's seam gives) is dropped.
  r = without_zero_area({{0, 1, 2}, {2, 2, 3}}, {&square});
  EXPECT_EQ(r.dropped, 1);
  EXPECT_EQ(r.triangles, (Tris{{0, 1, 2}}));
  // Left, with the reason: a split that would give the edge (4, 1) a third face (the tent's
  // (4, 1, 5) stands on it)...
  const std::vector<Vec3> tent = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.5, 0.5, 0}, {0.5, 0.5, 1}};
  r = without_zero_area({{0, 1, 2}, {2, 0, 4}, {4, 1, 5}, {1, 4, 0}}, {&tent});
  EXPECT_EQ(r.unrepaired, 1);
  EXPECT_NE(r.why.find("third"), std::string::npos) << r.why;
  // ...and a collapse that would pinch the surface: corners 0 and 5 coincide, and 5's other
  // face shares corner 1 with 0 though no face holds 0, 5 and 1.
  const std::vector<Vec3> pinch = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}, {0, -1, 0}, {0, 0, 0}, {1, 1, 0}};
  r = without_zero_area({{0, 1, 2}, {0, 5, 3}, {5, 1, 6}}, {&pinch});
  EXPECT_EQ(r.unrepaired, 1);
  EXPECT_NE(r.why.find("vertex"), std::string::npos) << r.why;
  // Corners collinear in the first frame only: left.
  std::vector<Vec3> moved = square;
  moved[4] += Vec3(0.1, 0, 0);
  r = without_zero_area({{0, 1, 2}, {0, 4, 3}, {4, 2, 3}, {2, 0, 4}}, {&square, &moved});
  EXPECT_EQ(r.unrepaired, 3);
}

// A `mesh` object whose file has a needle (a corner written twice, two faces closing the cut)
// is the clean file's cloth, particle for particle and frame for frame; one with a cap on a
// seam of faces loads whole: every face with area, the mass of the sheet's area.
TEST(ObjShells, ZeroAreaFacesLeaveTheCloth) {
  const std::string dir = (std::filesystem::temp_directory_path() / "taut_obj_zero_area").string();
  std::filesystem::create_directories(dir);
  const int n = 3;
  const std::vector<std::array<int, 3>> faces = sheet_faces(n);
  std::vector<Vec3> x;
  for (int v = 0; v < (n + 1) * (n + 1); ++v) x.push_back(sheet_vertex(n, v));
  auto write = [&](const std::string& name, const std::vector<Vec3>& p, const std::vector<std::array<int, 3>>& f) {
    std::ofstream out(dir + "/" + name);
    out.precision(17);
    for (const Vec3& q : p) out << "v " << q[0] << " " << q[1] << " " << q[2] << "\n";
    for (const auto& t : f) out << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
  };
  write("clean.obj", x, faces);
  // The needle at the interior corner 5 = (1, 1): its copy 16 takes the faces of 5 on one side of
  // the cut from 1 to 9 ... found here as the faces of 5 with a corner right of it (i = 2).
  std::vector<Vec3> xn = x;
  xn.push_back(x[5]);
  std::vector<std::array<int, 3>> fn = faces;
  for (auto& f : fn)
    if (std::find(f.begin(), f.end(), 5) != f.end() &&
        std::any_of(f.begin(), f.end(), [&](int v) { return v != 5 && v % (n + 1) == 2; }))
      for (int& v : f)
        if (v == 5) v = 16;
  // The cut runs from corner 1 (below 5) to corner 9 (above): close it with two needles, each
  // oriented against the edge it mends.
  auto directed = [&](int a, int b) {
    for (const auto& f : fn)
      for (int k = 0; k < 3; ++k)
        if (f[std::size_t(k)] == a && f[std::size_t((k + 1) % 3)] == b) return true;
    return false;
  };
  for (int q : {1, 9}) {
    // The needle holds 5 -> q where 5 -> q is missing, else q -> 5.
    if (!directed(q, 5) && directed(q, 16)) fn.push_back({5, 16, q});
    else fn.push_back({16, 5, q});
  }
  write("needle.obj", xn, fn);
  auto scene = [&](const std::string& file) {
    return parse_scene(R"({"name": "s", "dt": 0.01, "frames": 5, "gravity": [0, -9.81, 0],
      "solver": {"name": "xpbd", "iterations": 5, "substeps": 2},
      "objects": [{"name": "m", "type": "mesh", "file": ")" + file + R"(", "translate": [0, 1, 0],
        "pin": {"box_min": [-0.01, 0.9, -0.01], "box_max": [0.01, 1.1, 0.31]},
        "material": {"density": 0.2, "young": 1e5, "poisson": 0.3, "thickness": 0.001}}]})",
                       "s.json", dir);
  };
  const Model clean = build_model(scene("clean.obj")), mended = build_model(scene("needle.obj"));
  EXPECT_EQ(mended.rest_position, clean.rest_position);
  EXPECT_EQ(mended.objects[0].triangles, clean.objects[0].triangles);
  const State a = test::simulate(scene("clean.obj")), b = test::simulate(scene("needle.obj"));
  ASSERT_EQ(a.position.size(), b.position.size());
  EXPECT_EQ(std::memcmp(a.position.data(), b.position.data(), a.position.size() * sizeof(Vec3)), 0);
  // A cap: corner 16 halfway along the diagonal (5, 10), the face (5, 10, 9) split at it.
  std::vector<Vec3> xc = x;
  xc.push_back((x[5] + x[10]) / 2);
  std::vector<std::array<int, 3>> fc = faces;
  for (std::size_t q = 0; q < fc.size(); ++q)
    if (fc[q] == std::array<int, 3>{5, 9, 10}) {
      fc[q] = {5, 9, 16};
      fc.push_back({16, 9, 10});
      fc.push_back({5, 16, 10});
    }
  ASSERT_EQ(fc.size(), faces.size() + 2);
  write("cap.obj", xc, fc);
  const Model capped = build_model(scene("cap.obj"));
  EXPECT_EQ(capped.particle_count(), clean.particle_count() + 1);
  EXPECT_EQ(capped.objects[0].triangles.size(), faces.size() + 2);  // both faces on the diagonal split
  Real mass = 0, clean_mass = 0;
  for (Real w : capped.mass) mass += w;
  for (Real w : clean.mass) clean_mass += w;
  EXPECT_NEAR(mass, clean_mass, 1e-12 * clean_mass);
  const State c = test::simulate(scene("cap.obj"));
  for (const Vec3& p : c.position) ASSERT_TRUE(p.allFinite());
  std::filesystem::remove_all(dir);
}

// A mesh object is placed at translate + R (scale * v), R about x, then y, then z: a shell from
// an OBJ and a solid from a TetGen file, each vertex where the formula puts it (to rounding),
// the solid's tets still positive, and no rotation the same bits as the unrotated formula.
TEST(ObjShells, AMeshObjectIsPlacedByScaleRotateTranslate) {
  const std::string dir = (std::filesystem::temp_directory_path() / "taut_mesh_placed").string();
  std::filesystem::create_directories(dir);
  const std::vector<Vec3> v = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}};
  {
    std::ofstream f(dir + "/s.obj");
    for (const Vec3& p : v) f << "v " << p[0] << " " << p[1] << " " << p[2] << "\n";
    f << "f 1 2 3\nf 2 4 3\nf 2 5 4\n";
    std::ofstream n(dir + "/s.node"), e(dir + "/s.ele");
    n << "5 3 0 0\n";
    for (int k = 0; k < 5; ++k) n << k + 1 << " " << v[std::size_t(k)][0] << " " << v[std::size_t(k)][1] << " " << v[std::size_t(k)][2] << "\n";
    e << "2 4 0\n1 1 2 3 4\n2 2 3 4 5\n";
  }
  const Vec3 scale(2, 0.5, 3), translate(0.1, -0.2, 0.3), degrees(30, -45, 60);
  const Real r = std::numbers::pi / 180;
  const Mat3 R = (Eigen::AngleAxis<Real>(degrees.z() * r, Vec3::UnitZ()) * Eigen::AngleAxis<Real>(degrees.y() * r, Vec3::UnitY()) *
                  Eigen::AngleAxis<Real>(degrees.x() * r, Vec3::UnitX())).toRotationMatrix();
  auto model = [&](const std::string& file, const std::string& rotate) {
    return build_model(parse_scene(R"({"name": "s", "objects": [{"type": "mesh", "file": ")" + file +
                                       R"(", "scale": [2, 0.5, 3], "translate": [0.1, -0.2, 0.3])" + rotate +
                                       (file == "s.obj" ? R"(, "material": {"young": 1e5, "thickness": 0.001})" : "") + "}]}",
                                   "s.json", dir));
  };
  for (const std::string file : {"s.obj", "s.node"}) {
    SCOPED_TRACE(file);
    const Model m = model(file, R"(, "rotate": [30, -45, 60])");
    ASSERT_EQ(m.rest_position.size(), v.size());
    for (std::size_t k = 0; k < v.size(); ++k)
      EXPECT_NEAR((m.rest_position[k] - (translate + R * v[k].cwiseProduct(scale))).norm(), 0, 1e-15) << k;
    const Model flat = model(file, "");
    for (std::size_t k = 0; k < v.size(); ++k) EXPECT_EQ(flat.rest_position[k], v[k].cwiseProduct(scale) + translate);
  }
  const Model solid = model("s.node", R"(, "rotate": [30, -45, 60])");
  for (const auto& t : solid.objects[0].tetrahedra) {
    const auto& x = solid.rest_position;
    EXPECT_GT((x[t[1]] - x[t[0]]).dot((x[t[2]] - x[t[0]]).cross(x[t[3]] - x[t[0]])), 0);
  }
  std::filesystem::remove_all(dir);
}
