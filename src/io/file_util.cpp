// File helpers every format shares (src/io/frame_writer.hpp): atomic replacement and the
// shortest round-trip text of a double. In taut::core, so that core's OBJ reader and writer
// and every format target use one copy.
#include "io/frame_writer.hpp"

#include <taut/error.hpp>

#include <charconv>
#include <cstdio>
#include <fstream>

namespace taut {

namespace io_detail {

void write_file_atomically(const std::string& path, std::string_view bytes) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw InputError(path, "cannot write the frame file");
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!f) throw InputError(path, "cannot write the frame file");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw InputError(path, "cannot write the frame file");
}

std::string shortest(double value) {
  char buf[64];
  auto [p, ec] = std::to_chars(buf, buf + sizeof buf, value);
  return std::string(buf, p);
}

}  // namespace io_detail

}  // namespace taut
