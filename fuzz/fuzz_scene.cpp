// libFuzzer harness: the scene parser with `--set` overrides (taut::parse_scene, what `taut run
// SCENE --set PATH=VALUE` calls). An input is the scene's JSON text, then optionally a line
// `%%set` and one `PATH=VALUE` per line after it. Relative mesh paths resolve against scenes/,
// so a scene naming torus.obj reaches the mesh-object and collider checks.
// Property: a scene that parses parses again from its resolved_json (no overrides) to the
// same resolved_json (the checkpoint's scene hash is taken over that text).
#include <taut/error.hpp>
#include <taut/scene.hpp>

#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const auto [scene, set_lines] = taut_fuzz::split_at_line(input, "%%set");
  const std::vector<std::string> overrides = taut_fuzz::lines(set_lines);
  try {
    const taut::SceneDesc s = taut::parse_scene(std::string(scene), "fuzz.json", TAUT_SCENE_DIR, overrides);
    try {
      const taut::SceneDesc again = taut::parse_scene(s.resolved_json, "fuzz.json", TAUT_SCENE_DIR);
      if (again.resolved_json != s.resolved_json) taut_fuzz::violated("resolved_json does not read back to itself");
    } catch (const taut::InputError& e) {
      std::fprintf(stderr, "%s\n", e.what());
      taut_fuzz::violated("a parsed scene's resolved_json is refused");
    }
  } catch (const taut::InputError&) {
    // bad input, refused with a message: the expected outcome
  }
  return 0;
}
