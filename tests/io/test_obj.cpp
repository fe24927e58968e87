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
