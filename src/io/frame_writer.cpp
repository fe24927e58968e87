// The frame-format table, the OBJ writer behind it, and small helpers the writers share.
#include "io/frame_writer.hpp"

#include <taut/error.hpp>
#include <taut/model.hpp>
#include <taut/state.hpp>

#include <charconv>
#include <cstdio>
#include <fstream>

namespace taut {

namespace {

class ObjWriter final : public FrameWriter {
 public:
  void begin(const Model&, const std::string& dir, double) override { dir_ = dir; }
  void write(const Model& model, const State& state) override {
    write_obj_frame(frame_path(dir_, state.frame, "obj"), model, state);
  }

 private:
  std::string dir_;
};

}  // namespace

std::unique_ptr<FrameWriter> make_obj_writer() { return std::make_unique<ObjWriter>(); }

const std::vector<FrameFormat>& frame_format_table() {
  static const std::vector<FrameFormat> table = {
      {"obj", "Wavefront OBJ per frame, DIR/frame_NNNN.obj (shortest exact round-trip numbers)", make_obj_writer},
      {"ply", "binary little-endian PLY per frame, DIR/frame_NNNN.ply (double x y z, faces, edges)",
       make_ply_writer},
      {"vtu", "VTK XML unstructured grid per frame, DIR/frame_NNNN.vtu, plus the series DIR/frames.pvd",
       make_vtu_writer},
      {"pc2", "one point cache DIR/frames.pc2 for the whole run, plus DIR/frame_0000.obj", make_pc2_writer},
  };
  return table;
}

std::vector<std::string> frame_formats() {
  std::vector<std::string> names;
  for (const auto& f : frame_format_table()) names.push_back(f.name);
  return names;
}

std::unique_ptr<FrameWriter> make_frame_writer(const std::string& name) {
  for (const auto& f : frame_format_table())
    if (f.name == name) return f.make();
  return nullptr;
}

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
