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
#include <filesystem>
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

  // Frames 0..frame are in the cache from before: keep their frame + 1 samples, drop any later
  // ones (written after the checkpoint by the run that stopped), and append from there.
  void resume(const Model& model, const std::string& dir, double, int frame) override {
    dir_ = dir;
    path_ = dir + "/frames.pc2";
    points_ = model.particle_count();
    samples_ = std::size_t(frame) + 1;
    const std::uintmax_t keep = std::uintmax_t(header_bytes) + samples_ * points_ * 12;
    std::error_code ec;
    const std::uintmax_t size = std::filesystem::file_size(path_, ec);
    if (ec) throw InputError(path_, "cannot resume the point cache: " + ec.message() + " (was the run written with --format pc2?)");
    file_.open(path_, std::ios::binary | std::ios::in | std::ios::out);
    std::string header(std::size_t(header_bytes), '\0');
    if (file_) file_.read(header.data(), header_bytes);
    std::uint32_t points = 0;  // numPoints, little-endian at byte 16
    for (int b = 3; b >= 0; --b) points = points << 8 | std::uint8_t(header[std::size_t(16 + b)]);
    if (!file_ || header.compare(0, 12, std::string("POINTCACHE2\0", 12)) != 0 || points != points_ ||
        size < keep)
      throw InputError(path_, "cannot resume the point cache: it does not hold the " + std::to_string(samples_) +
                                  " samples of " + std::to_string(points_) + " points the checkpoint needs");
    file_.close();
    std::filesystem::resize_file(path_, keep, ec);
    if (ec) throw InputError(path_, "cannot resume the point cache: " + ec.message());
    file_.open(path_, std::ios::binary | std::ios::in | std::ios::out);
    if (!file_) throw InputError(path_, "cannot write the point cache");
    std::string count;
    io_detail::put_le<std::int32_t>(count, std::int32_t(samples_));
    put(samples_field, count);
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
