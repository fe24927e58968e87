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
#include <string>
#include <vector>

using namespace taut;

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
  // A 3 x 3 grid of quads (two triangles each), 0.1 m, in the y = 0 plane.
  const int n = 3;
  auto id = [&](int i, int j) { return j * (n + 1) + i; };
  std::vector<std::array<int, 3>> faces;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      faces.push_back({id(i, j), id(i, j + 1), id(i + 1, j + 1)});
      faces.push_back({id(i, j), id(i + 1, j + 1), id(i + 1, j)});
    }
  auto at = [&](int v) { return Vec3(0.1 * (v % (n + 1)), 0, 0.1 * (v / (n + 1))); };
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
