// PLY (Stanford polygon format), binary little-endian, one file per frame: DIR/frame_NNNN.ply.
//   element vertex   every particle in particle order, property double x y z
//   element face     every cloth/mesh triangle, property list uchar int vertex_indices
//   element edge     every rope segment, property int vertex1 vertex2 (omitted without ropes)
#include "io/frame_writer.hpp"

#include <taut/model.hpp>
#include <taut/state.hpp>

#include <array>
#include <cstdint>

namespace taut {

namespace {

// A header line must stay one line whatever an object is called.
std::string one_line(std::string s) {
  for (char& c : s)
    if (static_cast<unsigned char>(c) < 0x20) c = '_';
  return s;
}

class PlyWriter final : public FrameWriter {
 public:
  void begin(const Model& model, const std::string& dir, double) override {
    dir_ = dir;
    faces_ = edges_ = 0;
    for (const auto& o : model.objects) {
      faces_ += o.triangles.size();
      if (o.polyline.size() > 1) edges_ += o.polyline.size() - 1;
    }
  }

  void write(const Model& model, const State& state) override {
    using io_detail::put_le;
    const std::size_t n = model.particle_count();
    std::string out;
    out.reserve(512 + n * 24 + faces_ * 13 + edges_ * 8);
    out += "ply\nformat binary_little_endian 1.0\n";
    out += "comment taut frame " + std::to_string(state.frame) + " t=" + io_detail::shortest(state.time) + "\n";
    out += "comment vertices are particles in particle order, double precision x y z (metres)\n";
    out += "comment objects:";
    for (const auto& o : model.objects)
      out += " " + one_line(o.name) + "[" + std::to_string(o.first_particle) + "," +
             std::to_string(o.first_particle + o.particle_count) + ")";
    out += "\n";
    out += "element vertex " + std::to_string(n) + "\n";
    out += "property double x\nproperty double y\nproperty double z\n";
    out += "element face " + std::to_string(faces_) + "\n";
    out += "property list uchar int vertex_indices\n";
    if (edges_ > 0) {
      out += "element edge " + std::to_string(edges_) + "\n";
      out += "property int vertex1\nproperty int vertex2\n";
    }
    out += "end_header\n";
    for (std::size_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) put_le<double>(out, state.position[i][k]);
    for (const auto& o : model.objects)
      for (const auto& t : o.triangles) {
        put_le<std::uint8_t>(out, 3);
        for (Index v : t) put_le<std::int32_t>(out, v);
      }
    for (const auto& o : model.objects)
      for (std::size_t s = 0; s + 1 < o.polyline.size(); ++s) {
        put_le<std::int32_t>(out, o.polyline[s]);
        put_le<std::int32_t>(out, o.polyline[s + 1]);
      }
    io_detail::write_file_atomically(frame_path(dir_, state.frame, "ply"), out);
  }

 private:
  std::string dir_;
  std::size_t faces_ = 0, edges_ = 0;
};

}  // namespace

std::unique_ptr<FrameWriter> make_ply_writer() { return std::make_unique<PlyWriter>(); }

}  // namespace taut
