// PC2 point cache (Blender Mesh Cache modifier, 3ds Max Point Cache, Houdini): one file
// DIR/frames.pc2 for the whole run, plus DIR/frame_0000.obj as the mesh it animates.
//
//   char[12] "POINTCACHE2\0", int32 version = 1, int32 numPoints, float32 startFrame = 0,
//   float32 sampleRate = 1 (frames per sample), int32 numSamples,
//   then numSamples x numPoints x (x, y, z) float32, all little-endian.
//
// numSamples is patched after every frame, so the file is consistent even when a run stops
// early. Points are the particles in particle order, the vertex order of the OBJ frames.
#include "io/frame_writer.hpp"

#include <taut/error.hpp>
#include <taut/model.hpp>
#include <taut/state.hpp>

#include <cstdint>
#include <fstream>

namespace taut {

namespace {

constexpr std::streamoff header_bytes = 32;
constexpr std::streamoff samples_field = 28;  // offset of numSamples in the header

class Pc2Writer final : public FrameWriter {
 public:
  void begin(const Model& model, const std::string& dir, double) override {
    dir_ = dir;
    path_ = dir + "/frames.pc2";
    samples_ = 0;
    points_ = model.particle_count();
    file_.open(path_, std::ios::binary | std::ios::in | std::ios::out | std::ios::trunc);
    if (!file_) throw InputError(path_, "cannot write the point cache");
    std::string header("POINTCACHE2\0", 12);
    io_detail::put_le<std::int32_t>(header, 1);
    io_detail::put_le<std::int32_t>(header, std::int32_t(points_));
    io_detail::put_le<float>(header, 0.0f);
    io_detail::put_le<float>(header, 1.0f);
    io_detail::put_le<std::int32_t>(header, 0);
    put(0, header);
  }

  void write(const Model& model, const State& state) override {
    if (state.frame == 0) write_obj_frame(frame_path(dir_, 0, "obj"), model, state);
    std::string sample;
    sample.reserve(points_ * 12);
    for (std::size_t i = 0; i < points_; ++i)
      for (int k = 0; k < 3; ++k) io_detail::put_le<float>(sample, static_cast<float>(state.position[i][k]));
    put(header_bytes + std::streamoff(samples_ * sample.size()), sample);
    ++samples_;
    std::string count;
    io_detail::put_le<std::int32_t>(count, std::int32_t(samples_));
    put(samples_field, count);
  }

  void finish(const Model&) override { file_.close(); }

 private:
  void put(std::streamoff at, const std::string& bytes) {
    file_.seekp(at);
    file_.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    file_.flush();
    if (!file_) throw InputError(path_, "cannot write the point cache");
  }

  std::string dir_, path_;
  std::fstream file_;
  std::size_t points_ = 0, samples_ = 0;
};

}  // namespace

std::unique_ptr<FrameWriter> make_pc2_writer() { return std::make_unique<Pc2Writer>(); }

}  // namespace taut
