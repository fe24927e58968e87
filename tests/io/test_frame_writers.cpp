// The frame-format table and the run loop's use of it. The file contents are checked by the
// real readers (VTK, Blender) in tests/io/test_formats.sh; here: names, errors, bookkeeping.
#include "io/frame_writer.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

namespace taut {
namespace {

namespace fs = std::filesystem;

const char* rope_scene = R"({"name": "r", "dt": 0.01, "frames": 3,
  "objects": [{"name": "rope", "type": "rope", "start": [0, 0, 0], "end": [1, 0, 0], "segments": 4,
               "pin": {"indices": [0]}}]})";

struct TempDir {
  fs::path path = fs::temp_directory_path() / ("taut_writers_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
                                               "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  TempDir() { fs::remove_all(path); }
  ~TempDir() { fs::remove_all(path); }
};

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}

TEST(FrameWriters, TableListsEveryFormat) {
  EXPECT_EQ(frame_formats(), (std::vector<std::string>{"obj", "ply", "vtu", "pc2"}));
  for (const auto& name : frame_formats()) EXPECT_NE(make_frame_writer(name), nullptr) << name;
  EXPECT_EQ(make_frame_writer("vtk"), nullptr);
  EXPECT_EQ(make_frame_writer("OBJ"), nullptr);
}

TEST(FrameWriters, UnknownFormatFailsBeforeWritingAnything) {
  TempDir dir;
  RunOptions options;
  options.out_dir = (dir.path / "out").string();
  options.formats = {"vtu", "pc2", "stl"};
  RunInfo info;
  try {
    run_simulation(test::scene_from_json(rope_scene), options, info);
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where(), "--format");
    EXPECT_NE(e.message().find("'stl'"), std::string::npos) << e.message();
    EXPECT_NE(e.message().find("obj, ply, vtu, pc2"), std::string::npos) << e.message();
  }
  EXPECT_FALSE(fs::exists(dir.path / "out"));
}

TEST(FrameWriters, RepeatedFormatIsWrittenOnce) {
  TempDir dir;
  RunOptions options;
  options.out_dir = dir.path.string();
  options.formats = {"pc2", "obj", "pc2"};
  RunInfo info;
  run_simulation(test::scene_from_json(rope_scene), options, info);
  const std::string pc2 = slurp(dir.path / "frames.pc2");
  ASSERT_EQ(pc2.size(), 32u + 4 * 5 * 12);  // 4 samples (frames 0-3) of 5 points
  std::int32_t samples = 0;
  std::memcpy(&samples, pc2.data() + 28, 4);
  EXPECT_EQ(samples, 4);
  EXPECT_TRUE(fs::exists(dir.path / "frame_0003.obj"));
}

TEST(FrameWriters, ObjThroughTheWriterIsWriteObjFrame) {
  TempDir dir;
  RunOptions options;
  options.out_dir = dir.path.string();
  options.formats = {"obj"};
  RunInfo info;
  const SceneDesc scene = test::scene_from_json(rope_scene);
  run_simulation(scene, options, info);
  const Model model = build_model(scene);
  const State s0 = initial_state(model);
  write_obj_frame((dir.path / "direct.obj").string(), model, s0);
  EXPECT_EQ(slurp(dir.path / "frame_0000.obj"), slurp(dir.path / "direct.obj"));
  for (const auto& e : fs::directory_iterator(dir.path))
    EXPECT_NE(e.path().extension(), ".tmp") << e.path();
}

}  // namespace
}  // namespace taut
