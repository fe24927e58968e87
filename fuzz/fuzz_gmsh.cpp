// libFuzzer harness: the Gmsh ASCII .msh reader, taut::read_gmsh (format 2.2 and 4.1: the
// corpus holds both, and the $MeshFormat line picks the reader's path), through read_tet_mesh
// as a scene's `"file": "x.msh"` reaches it. Properties: tet_mesh_check.hpp.
#include <taut/error.hpp>
#include <taut/io.hpp>

#include "tet_mesh_check.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path =
      taut_fuzz::write_file("fuzz.msh", std::string_view(reinterpret_cast<const char*>(data), size));
  try {
    taut_fuzz::check_tet_mesh(taut::read_tet_mesh(path));
  } catch (const taut::InputError&) {
  }
  return 0;
}
