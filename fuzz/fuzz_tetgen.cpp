// libFuzzer harness: the TetGen reader, taut::read_tetgen. An input is the .node file, a line
// `%%ele`, then the .ele file; both are written next to each other and read through the .node
// path (the reader finds the .ele by its stem). Properties: tet_mesh_check.hpp.
#include <taut/error.hpp>
#include <taut/io.hpp>

#include "tet_mesh_check.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto [node, ele] =
      taut_fuzz::split_at_line(std::string_view(reinterpret_cast<const char*>(data), size), "%%ele");
  const std::string node_path = taut_fuzz::write_file("fuzz.node", node);
  taut_fuzz::write_file("fuzz.ele", ele);
  try {
    taut_fuzz::check_tet_mesh(taut::read_tet_mesh(node_path));
  } catch (const taut::InputError&) {
  }
  return 0;
}
