// Scene parsing through the API: JSON paths in errors, overrides, defaults.
#include "test_util.hpp"

#include <gtest/gtest.h>

using namespace taut;

namespace {
std::string where_of(const std::string& json, const std::vector<std::string>& overrides = {}) {
  try {
    test::scene_from_json(json, overrides);
  } catch (const InputError& e) {
    return e.where();
  }
  return "no error";
}
const char* rope = R"({"type": "rope", "material": {"density": 0.1}})";
}  // namespace

TEST(Scene, ErrorsNameTheJsonPath) {
  EXPECT_EQ(where_of(std::string(R"({"objects": [)") + rope + R"(, {"type": "cloth", "material": {"poisson": 0.7}}]})"),
            "test.json:objects[1].material.poisson");
  EXPECT_EQ(where_of(std::string(R"({"solver": {"iterations": 0}, "objects": [)") + rope + "]}"), "test.json:solver.iterations");
  EXPECT_EQ(where_of(std::string(R"({"objects": [)") + rope + R"(], "gravity": [0, 1]})"), "test.json:gravity");
  EXPECT_EQ(where_of(std::string(R"({"objects": [)") + rope + R"(], "colour": 1})"), "test.json:colour");
  EXPECT_EQ(where_of(R"({"objects": [{"type": "rope",)"), "test.json:1:30");  // end of input, one past the last character
}

TEST(Scene, OverridesAreValidatedLikeTheFile) {
  const std::string json = std::string(R"({"objects": [)") + rope + "]}";
  const SceneDesc s = test::scene_from_json(json, {"solver.iterations=7", "objects.0.segments=3", "name=renamed"});
  EXPECT_EQ(s.solver.iterations, 7);
  EXPECT_EQ(s.objects[0].segments, 3);
  EXPECT_EQ(s.name, "renamed");
  EXPECT_EQ(where_of(json, {"objects.0.segments=-1"}), "test.json:objects[0].segments");
  EXPECT_EQ(where_of(json, {"objects.3.segments=2"}), "--set objects.3.segments");
}

// Found by fuzz_scene (docs/reliability.md): a --set value or path that is not UTF-8 became a
// JSON string that nlohmann's dump() refused with type_error 316, which `taut run` reported as
// exit 1 with nlohmann's text. It is bad input: InputError naming the override.
TEST(Scene, OverrideThatIsNotUtf8IsRefused) {
  const std::string json = std::string(R"({"objects": [)") + rope + "]}";
  EXPECT_EQ(where_of(json, {"description=caf\xff"}), "--set description");
  EXPECT_EQ(where_of(json, {"name=a\xc3"}), "--set name");          // truncated 2-byte sequence
  EXPECT_EQ(where_of(json, {"name=\xed\xa0\x80"}), "--set name");  // a surrogate, U+D800
  EXPECT_EQ(where_of(json, {"name=\xc0\xaf"}), "--set name");       // overlong '/'
  EXPECT_EQ(where_of(json, {"x\xfe=1"}), "--set");                   // the path itself
  try {
    test::scene_from_json(json, {"description=caf\xff"});
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.message(), "not valid UTF-8 (byte 0xFF at offset 15); scene text is UTF-8");
  }
  // Well-formed multi-byte text still passes: 2, 3 and 4 bytes.
  const SceneDesc s = test::scene_from_json(json, {"description=caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x99\x82"});
  EXPECT_EQ(s.objects.size(), 1u);
}

// The two halves of load_scene the Python module uses: the source text, and overrides applied
// to text. Validating the overridden text gives what load_scene with the overrides gives.
TEST(Scene, SourceAndOverriddenTextAreLoadScenesOwn) {
  const SceneSource src = read_scene_source("rope");
  EXPECT_EQ(src.where, "builtin:rope");
  const std::vector<std::string> set = {"solver.iterations=7", "dt=0.001", "objects.0.segments=4"};
  const std::string text = override_scene_json(src.text, src.where, set);
  const SceneDesc a = parse_scene(text, src.where, src.base_dir);
  const SceneDesc b = load_scene("rope", set);
  EXPECT_EQ(a.solver.iterations, 7);
  EXPECT_EQ(a.dt, b.dt);  // the text holds the double that reads back exactly
  EXPECT_EQ(a.objects[0].segments, 4);
  EXPECT_EQ(a.objects[0].material.young, b.objects[0].material.young);
  try {
    override_scene_json(src.text, src.where, {"objects.9.segments=2"});
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where(), "--set objects.9.segments");
  }
  try {
    read_scene_source("no_such_scene.json");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where(), "no_such_scene.json");
  }
}

TEST(Scene, ClothGridAndMassesFollowTheScene) {
  const Model m = build_model(test::scene_from_json(R"({"objects": [{"type": "cloth", "size": [2, 1],
      "resolution": [5, 3], "material": {"density": 0.3}}]})"));
  ASSERT_EQ(m.particle_count(), 15u);
  double mass = 0;
  for (double x : m.mass) mass += x;
  EXPECT_NEAR(mass, 0.3 * 2 * 1, 1e-12);  // density per area times area
  // 4 x 2 quads: 8 x 2 triangles, edges = 4*3 + 5*2 + 8 diagonals = 30, interior hinges = 30 - 12 boundary.
  EXPECT_EQ(m.distance.size(), 30u);
}

// "stretch": "membrane" needs young and thickness and refuses a stretch compliance; errors name
// the key. Projective dynamics refuses membranes by name.
TEST(Scene, MembraneStretchIsValidated) {
  auto cloth = [](const std::string& material) {
    return R"({"objects": [{"type": "cloth", "resolution": [3, 3], "bending": "none", "material": )" + material + "}]}";
  };
  EXPECT_EQ(where_of(cloth(R"({"stretch": "membrane", "thickness": 0.001})")), "test.json:objects[0].material.stretch");
  EXPECT_EQ(where_of(cloth(R"({"stretch": "membrane", "young": 1e5})")), "test.json:objects[0].material.stretch");
  EXPECT_EQ(where_of(cloth(R"({"stretch": "membrane", "young": 1e5, "thickness": 0.001, "stretch_compliance": 1})")),
            "test.json:objects[0].material.stretch_compliance");
  EXPECT_EQ(where_of(cloth(R"({"stretch": "fem"})")), "test.json:objects[0].material.stretch");
  const SceneDesc s = test::scene_from_json(cloth(R"({"stretch": "membrane", "young": 1e5, "thickness": 0.001})"));
  const Model m = build_model(s);
  EXPECT_EQ(m.membranes.size(), 8u);  // 2 x 2 cells, 2 triangles each
  EXPECT_EQ(m.distance.size(), 0u);
  SolverDesc projective;
  projective.name = "projective";
  try {
    make_solver(projective, m);
    ADD_FAILURE() << "projective accepted membranes";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("membranes"), std::string::npos) << e.what();
  }
}

TEST(Scene, CameraIsParsedStrictly) {
  const std::string head = std::string(R"({"objects": [)") + rope + R"(], "camera": )";
  const SceneDesc s = test::scene_from_json(head + R"({"position": [1, 2, 3], "target": [0, 0.5, 0], "fov": 30}})");
  ASSERT_TRUE(s.camera);
  EXPECT_EQ(s.camera->position, Vec3(1, 2, 3));
  EXPECT_EQ(s.camera->target, Vec3(0, 0.5, 0));
  EXPECT_EQ(s.camera->fov, 30);
  EXPECT_EQ(test::scene_from_json(head + R"({"position": [1, 2, 3], "target": [0, 0, 0]}})").camera->fov, 40);
  EXPECT_FALSE(test::scene_from_json(std::string(R"({"objects": [)") + rope + "]}").camera);
  EXPECT_EQ(where_of(head + R"({"position": [1, 2, 3], "target": [0, 0, 0], "fov": 180}})"), "test.json:camera.fov");
  EXPECT_EQ(where_of(head + R"({"position": [1, 2, 3], "target": [0, 0, 0], "zoom": 2}})"), "test.json:camera.zoom");
  EXPECT_EQ(where_of(head + R"({"position": [1, 2, 3], "target": [1, 2, 3]}})"), "test.json:camera.target");
  EXPECT_EQ(where_of(head + R"({"target": [1, 2, 3]}})"), "test.json:camera.position");
  EXPECT_EQ(where_of(head + R"({"position": [1, 2], "target": [0, 0, 0]}})"), "test.json:camera.position");
  EXPECT_EQ(where_of(head + R"(3})"), "test.json:camera");
  EXPECT_EQ(where_of(std::string(R"({"objects": [)") + rope + "]}", {"camera.fov=20"}), "test.json:camera.position");  // --set makes a camera without position
}
