// The frame-format table and the OBJ writer behind it (the shared helpers: io/file_util.cpp).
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

}  // namespace taut
