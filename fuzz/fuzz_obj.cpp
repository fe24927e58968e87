// libFuzzer harness: the OBJ readers, taut::read_obj (mesh objects and colliders of a scene)
// and taut::read_obj_frame (taut render reads the frames back), on the same bytes.
// Properties: every index a reader returns is in range of the vertices it returned.
#include <taut/error.hpp>
#include <taut/io.hpp>

#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path =
      taut_fuzz::write_file("fuzz.obj", std::string_view(reinterpret_cast<const char*>(data), size));
  try {
    const taut::TriangleMesh m = taut::read_obj(path);
    const auto n = static_cast<taut::Index>(m.vertices.size());
    if (m.triangles.size() != m.triangle_line.size()) taut_fuzz::violated("read_obj: a triangle without its line");
    for (const auto& t : m.triangles)
      for (taut::Index v : t)
        if (v < 0 || v >= n) taut_fuzz::violated("read_obj: triangle index out of range");
  } catch (const taut::InputError&) {
  }
  try {
    const taut::ObjFrame f = taut::read_obj_frame(path);
    const auto n = static_cast<taut::Index>(f.vertices.size());
    for (const auto& o : f.objects) {
      for (const auto& t : o.triangles)
        for (taut::Index v : t)
          if (v < 0 || v >= n) taut_fuzz::violated("read_obj_frame: triangle index out of range");
      for (const auto& l : o.polylines)
        for (taut::Index v : l)
          if (v < 0 || v >= n) taut_fuzz::violated("read_obj_frame: line index out of range");
    }
  } catch (const taut::InputError&) {
  }
  return 0;
}
