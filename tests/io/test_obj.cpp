// OBJ frames are the state: positions round-trip exactly through the writer and reader.
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>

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
