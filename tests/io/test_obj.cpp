// OBJ frames are the state: positions round-trip exactly through the writer and reader.
#include "test_util.hpp"

#include <gtest/gtest.h>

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
